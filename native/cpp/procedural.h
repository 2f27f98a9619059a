// Blender's procedural textures (Noise, White Noise, Voronoi, Wave), evaluated the way Cycles
// does: Perlin gradient noise over Bob Jenkins' lookup3 integer hash, the same fractal sums,
// seeds and float precision guards, so values agree with Cycles to float rounding.
#pragma once
#include "graph_modes.h"
#include "math.h"

namespace vxpg {
namespace proc {

// Fractal types of the Noise texture (the NOISE_TYPES of graph_modes.h).
#define VXPG_NT(n) NT_##n,
enum NoiseType { VXPG_NOISE_TYPES(VXPG_NT) };
#undef VXPG_NT

struct NoiseParams {
  int dims = 3;  // 1 (W only), 2 (x, y), 3, 4 (x, y, z, W)
  int type = NT_FBM;
  bool normalize = true;
  float scale = 5, detail = 2, roughness = 0.5f, lacunarity = 2, offset = 0, gain = 1, distortion = 0;
};

// Noise Texture: returns Fac; *color (when non-null) gets the Color output.
float noise_texture(const NoiseParams& p, const Vec3& co, float w, Vec3* color);

// White Noise Texture: returns Value; *color gets Color.
float white_noise(int dims, const Vec3& co, float w, Vec3* color);

#define VXPG_VF(n) VF_##n,
enum VoronoiFeature { VXPG_VORONOI_FEATURES(VXPG_VF) };
#undef VXPG_VF
#define VXPG_VM(n) VM_##n,
enum VoronoiMetric { VXPG_VORONOI_METRICS(VXPG_VM) };
#undef VXPG_VM

struct VoronoiParams {
  int dims = 3, feature = VF_F1, metric = VM_EUCLIDEAN;
  bool normalize = false;
  bool int_hash = true;  // Blender 5's integer (PCG) cell hash; false: Blender 4's float hash
  float scale = 5, detail = 0, roughness = 0.5f, lacunarity = 2, smoothness = 1, exponent = 0.5f, randomness = 1;
};

struct VoronoiResult {
  float distance = 0, w = 0, radius = 0;
  Vec3 color, position;
};

VoronoiResult voronoi_texture(const VoronoiParams& p, const Vec3& co, float w);

struct WaveParams {
  int type = 0;       // 0 bands, 1 rings
  int bands_dir = 0;  // X, Y, Z, DIAGONAL
  int rings_dir = 0;  // X, Y, Z, SPHERICAL
  int profile = 0;    // SIN, SAW, TRI
  float scale = 5, distortion = 0, detail = 2, detail_scale = 1, detail_roughness = 0.5f, phase = 0;
};

float wave_texture(const WaveParams& p, const Vec3& co);

// Exposed for tests of the building blocks.
uint32_t hash_u32(uint32_t kx);
uint32_t hash_u32x4(uint32_t kx, uint32_t ky, uint32_t kz, uint32_t kw);

}  // namespace proc
}  // namespace vxpg
