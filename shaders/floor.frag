#version 330 core
// Floor grid: anti-aliased minor and major lines, diffuse-lit by the point light,
// fading into the sky's horizon colour towards the edge.

in vec3 vWorldPos;

uniform vec3 floorCenter;
uniform float floorHalfSize;
uniform float gridSpacing;     // metres between minor lines
uniform int majorEvery;        // a major line every n minor lines
uniform vec3 floorColor;
uniform vec3 lineColor;
uniform vec3 horizonColor;
uniform vec3 ambientColor;
uniform float ambientStr;
uniform vec3 lightPos;
uniform vec3 lightColor;
uniform float lightIntensity;

out vec4 fragColor;

float gridLine(vec2 coord)
{
    vec2 d = abs(fract(coord - 0.5) - 0.5) / max(fwidth(coord), vec2(1e-6));
    return 1.0 - min(min(d.x, d.y), 1.0);
}

void main()
{
    vec2 xz = vWorldPos.xz;
    float minor = gridLine(xz / gridSpacing);
    float major = gridLine(xz / (gridSpacing * float(majorEvery)));
    vec3 base = mix(floorColor, lineColor, max(minor * 0.45, major));

    vec3 l = normalize(lightPos - vWorldPos);
    float diffuse = max(l.y, 0.0);
    vec3 color = (ambientStr * ambientColor + diffuse * lightColor * lightIntensity) * base;

    float r = length(vWorldPos.xz - floorCenter.xz) / floorHalfSize;
    color = mix(color, horizonColor, smoothstep(0.45, 1.0, r));
    fragColor = vec4(color, 1.0);
}
