#version 330 core
// Background: one triangle covering the screen, at the far plane.

uniform mat4 invViewProj;

out vec3 vDirection;

void main()
{
    vec2 corner = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
    vec4 far = invViewProj * vec4(corner, 1.0, 1.0);
    vec4 near = invViewProj * vec4(corner, -1.0, 1.0);
    vDirection = far.xyz / far.w - near.xyz / near.w;
    gl_Position = vec4(corner, 1.0, 1.0);
}
