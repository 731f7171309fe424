#version 330 core
// Sky gradient by the elevation of the view ray: ground colour below the horizon,
// horizon colour at it, zenith colour overhead.

in vec3 vDirection;

uniform vec3 zenithColor;
uniform vec3 horizonColor;
uniform vec3 groundColor;

out vec4 fragColor;

void main()
{
    float e = normalize(vDirection).y;
    vec3 c = e >= 0.0 ? mix(horizonColor, zenithColor, pow(e, 0.6))
                      : mix(horizonColor, groundColor, pow(-e, 0.4));
    fragColor = vec4(c, 1.0);
}
