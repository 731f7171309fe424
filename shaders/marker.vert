#version 330 core
// Unlit marker geometry (the point light's sphere).

in vec3 inPosition;

uniform mat4 viewProj;
uniform mat4 model;

void main()
{
    gl_Position = viewProj * model * vec4(inPosition, 1.0);
}
