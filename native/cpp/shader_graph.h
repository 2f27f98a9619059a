// Texture and utility node graphs of a material, translated from Blender's shader nodes by
// addon/export/shader_graph.py. Nodes are stored in dependency order (inputs have smaller
// indices) and evaluated once per shading point into a small stack array; closure parameters
// refer to node outputs. Every value is RGB + alpha: floats are stored broadcast (f, f, f), so
// float -> colour/vector conversion is free; the exporter inserts explicit Gray / Average nodes
// for colour/vector -> float, as Blender's implicit socket conversions do.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>
#include "graph_modes.h"
#include "texture.h"

namespace vxpg {

struct Mesh;
struct Instance;

// Shading point seen by a graph. Geometry inputs are computed on demand (UVs, tangents).
struct ShadeContext {
  Vec3 P, N, Ng, I;      // world position, shading normal, geometric normal (both facing I), incoming (towards viewer)
  Vec3 Pobj, Nobj, gen;  // object-space position and normal, Generated coordinates
  bool backfacing = false;
  const Mesh* mesh = nullptr;
  const Instance* inst = nullptr;
  uint32_t prim = 0;
  float b0 = 1, b1 = 0, b2 = 0;
  Vec3 uv(int layer) const;                             // (u, v, 0); (0, 0, 0) if the mesh lacks it
  bool tangent(int layer, Vec3* T, float* sign) const;  // world-space MikkTSpace tangent
  Vec3 object_normal_to_world(const Vec3& n) const;
  // Blender's default tangent: radial around the object's Z axis from Generated coordinates.
  Vec3 radial_tangent(int axis = 2) const;
  // Bump mapping: this context moved by dP along the surface (P, barycentrics and the
  // coordinates derived from them); bump_eps is the finite-difference step.
  void shifted(const Vec3& dP, ShadeContext* out) const;
  float bump_eps = 1e-4f;
};

struct GraphNode {
  GOp op = GOp::Const;
  int mode = 0;  // fields by op: graph_modes.h
  int in[5] = {-1, -1, -1, -1, -1};
  float p[12] = {0};  // constants (Const value, Mapping transform, flags)
  int tex = -1;       // image id (Image) or LUT id (Lut)
};

struct ShaderGraph {
  std::vector<GraphNode> nodes;
  std::vector<std::vector<float>> luts;  // ColorRamp: 4 floats/entry; RGB Curves: 3 floats/entry
  static constexpr int kMaxNodes = 256;
  // Evaluates every node; out must hold nodes.size() values.
  void eval(const ShadeContext& ctx, const std::vector<std::unique_ptr<ImageTexture>>& images, Rgba* out) const {
    eval_upto(ctx, images, out, nodes.size());
  }
  // Nodes [0, end) only.
  void eval_upto(const ShadeContext& ctx, const std::vector<std::unique_ptr<ImageTexture>>& images, Rgba* out,
                 size_t end) const;
  // Throws std::invalid_argument on an out-of-order input, unknown op, invalid mode or missing
  // image/LUT.
  void validate(size_t num_images) const;

 private:
  // Node i from the values of the nodes before it.
  Rgba eval_node(size_t i, const ShadeContext& ctx, const std::vector<std::unique_ptr<ImageTexture>>& images,
                 const Rgba* out) const;
  float eval_shifted(size_t hi, const ShadeContext& ctx, const std::vector<std::unique_ptr<ImageTexture>>& images,
                     const Rgba* centre) const;
};

}  // namespace vxpg
