#version 330 core

uniform vec4 markerColor;

out vec4 fragColor;

void main()
{
    fragColor = markerColor;
}
