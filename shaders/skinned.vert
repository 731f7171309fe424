#version 330 core
// Skinned mesh vertex shader: GPU skinning (see skinning.glsl), then view-projection.
// Bone matrices are in world space, so the skinned vertex is a world position.

#include "skinning.glsl"

in vec3 inPosition;
in vec3 inNormal;
in vec2 inUV;
in ivec4 inJoints;
in vec4 inWeights;
in vec4 inColor;

uniform mat4 viewProj;
uniform int shadeMode;          // 0: material / texture / vertex colour, 1: bone weights
uniform vec3 weightPalette[32]; // colour of joint j is weightPalette[j % 32]

out vec3 vWorldPos;
out vec3 vNormal;
out vec2 vUV;
out vec4 vColor;

void main()
{
    vec3 p;
    vec3 n;
    skin(inPosition, inNormal, inJoints, inWeights, instanceBoneBase(gl_InstanceID), p, n);
    vWorldPos = p;
    vNormal = n;
    vUV = inUV;
    if (shadeMode == 1) {
        vec3 c = vec3(0.0);
        for (int i = 0; i < 4; i++) {
            c += inWeights[i] * weightPalette[inJoints[i] % 32];
        }
        vColor = vec4(c, 1.0);
    } else {
        vColor = inColor;
    }
    gl_Position = viewProj * vec4(p, 1.0);
}
