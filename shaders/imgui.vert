#version 330 core
// Dear ImGui geometry: 2-D positions in window pixels, top-left origin.

in vec2 Position;
in vec2 UV;
in vec4 Color;

uniform mat4 ProjMtx;

out vec2 Frag_UV;
out vec4 Frag_Color;

void main()
{
    Frag_UV = UV;
    Frag_Color = Color;
    gl_Position = ProjMtx * vec4(Position, 0.0, 1.0);
}
