#version 330 core
// Transform-feedback pass: the same skin() as skinned.vert, with the skinned
// position and normal captured into a buffer instead of rasterised. Used to read
// GPU skinning back (tests, tools).

#include "skinning.glsl"

in vec3 inPosition;
in vec3 inNormal;
in ivec4 inJoints;
in vec4 inWeights;

out vec3 outPosition;
out vec3 outNormal;

void main()
{
    skin(inPosition, inNormal, inJoints, inWeights, instanceBoneBase(gl_InstanceID),
         outPosition, outNormal);
}
