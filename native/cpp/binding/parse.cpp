// Dicts from the add-on's exporter -> core structs: materials (closures, shader graphs), lights
// and cameras. Every key is checked for type (as<T> names it) and every node reference for range.
#include "binding.h"

#include <stdexcept>
#include <string>

namespace vxpg::binding {

namespace {

ClosureKind closure_kind(const std::string& s) {
  if (s == "principled") return ClosureKind::Principled;
  if (s == "diffuse") return ClosureKind::Diffuse;
  if (s == "glossy") return ClosureKind::Glossy;
  if (s == "glass") return ClosureKind::Glass;
  throw std::invalid_argument("unknown closure kind '" + s + "'");
}

// {"ref": node}: a node of the material's graph (its range is checked again against the graph
// by Material::validate_refs; here, that it fits the int16 it is stored in).
int16_t node_ref(nb::handle v) {
  int r = as<int>(as<nb::dict>(v, "ref", "a dict")["ref"], "ref", "an integer");
  if (r < 0 || r > INT16_MAX)
    throw std::invalid_argument("material: graph reference " + std::to_string(r) + " out of range");
  return int16_t(r);
}

}  // namespace

MaterialSide parse_side(const nb::dict& d) {
  MaterialSide side;
  if (d.contains("closures")) {
    for (nb::handle h : as<nb::list>(d["closures"], "closures", "a list")) {
      nb::dict c = as<nb::dict>(h, "closures", "a list of dicts");
      Closure cl;
      cl.kind = closure_kind(as<std::string>(c["kind"], "kind", "a string"));
      // A parameter is a constant or {"ref": node} (a node of the material's graph).
      auto param = [&](const char* k, int slot, auto set) {
        if (!c.contains(k)) return;
        nb::handle v = c[k];
        if (nb::isinstance<nb::dict>(v)) cl.ref[slot] = node_ref(v);
        else set();
      };
      param("weight", kParamWeight, [&] { cl.weight = get_f(c, "weight", 1); });
      param("base", kParamBase, [&] { cl.base = get_v(c, "base", Vec3(0.8f)); });
      param("metallic", kParamMetallic, [&] { cl.metallic = get_f(c, "metallic", 0); });
      param("roughness", kParamRoughness, [&] { cl.roughness = get_f(c, "roughness", 0.5f); });
      param("ior", kParamIor, [&] { cl.ior = get_f(c, "ior", 1.5f); });
      param("transmission", kParamTransmission, [&] { cl.transmission = get_f(c, "transmission", 0); });
      if (c.contains("multiscatter")) cl.multiscatter = as<bool>(c["multiscatter"], "multiscatter", "a bool");
      param("specular_tint", kParamSpecularTint, [&] { cl.specular_tint = get_v(c, "specular_tint", Vec3(1)); });
      param("coat_weight", kParamCoatWeight, [&] { cl.coat_weight = get_f(c, "coat_weight", 0); });
      param("coat_roughness", kParamCoatRoughness, [&] { cl.coat_roughness = get_f(c, "coat_roughness", 0.03f); });
      param("coat_ior", kParamCoatIor, [&] { cl.coat_ior = get_f(c, "coat_ior", 1.5f); });
      param("coat_tint", kParamCoatTint, [&] { cl.coat_tint = get_v(c, "coat_tint", Vec3(1)); });
      param("anisotropic", kParamAnisotropic, [&] { cl.anisotropic = get_f(c, "anisotropic", 0); });
      param("aniso_rotation", kParamAnisoRotation, [&] { cl.aniso_rotation = get_f(c, "aniso_rotation", 0); });
      param("tangent", kParamTangent, [] {});  // only a graph reference means anything
      side.closures.push_back(cl);
    }
  }
  auto color_or_ref = [&](const char* k, Color* dst, int16_t* ref) {
    if (!d.contains(k) || d[k].is_none()) return;
    if (nb::isinstance<nb::dict>(d[k])) *ref = node_ref(d[k]);
    else *dst = get_v(d, k, Vec3(0));
  };
  color_or_ref("emission", &side.emission, &side.emission_ref);
  color_or_ref("transparency", &side.transparency, &side.transparency_ref);
  Color unused;
  color_or_ref("normal", &unused, &side.normal_ref);
  if (!is_finite(side.emission)) side.emission = Vec3(0);
  if (!is_finite(side.transparency)) side.transparency = Vec3(0);
  side.transparency = vmin(vmax(side.transparency, Vec3(0)), Vec3(1));
  return side;
}

namespace {

GOp graph_op(const std::string& s) {
  GOp op;
  if (!graph_op_from_name(s, &op)) throw std::invalid_argument("unknown shader graph op '" + s + "'");
  return op;
}

}  // namespace

std::shared_ptr<const ShaderGraph> parse_graph(const nb::dict& d) {
  auto g = std::make_shared<ShaderGraph>();
  for (nb::handle h : as<nb::list>(d["nodes"], "nodes", "a list")) {
    nb::dict nd = as<nb::dict>(h, "nodes", "a list of dicts");
    GraphNode n;
    n.op = graph_op(as<std::string>(nd["op"], "op", "a string"));
    n.mode = get_i(nd, "mode", 0);
    n.tex = get_i(nd, "tex", -1);
    if (nd.contains("in")) {
      std::vector<int> ins = as<std::vector<int>>(nd["in"], "in", "a list of integers");
      if (ins.size() > 5) throw std::invalid_argument("shader graph node with more than 5 inputs");
      for (size_t k = 0; k < ins.size(); ++k) n.in[k] = ins[k];
    }
    if (nd.contains("p")) {
      std::vector<float> ps = as<std::vector<float>>(nd["p"], "p", "a list of numbers");
      if (ps.size() > 12) throw std::invalid_argument("shader graph node with more than 12 constants");
      for (size_t k = 0; k < ps.size(); ++k) n.p[k] = ps[k];
    }
    g->nodes.push_back(n);
  }
  if (d.contains("luts"))
    for (nb::handle h : as<nb::list>(d["luts"], "luts", "a list"))
      g->luts.push_back(as<std::vector<float>>(h, "luts", "lists of numbers"));
  return g;
}

Material parse_material(const nb::dict& d) {
  Material m;
  m.front = parse_side(as<nb::dict>(d["front"], "front", "a dict"));
  m.back =
      (d.contains("back") && !d["back"].is_none()) ? parse_side(as<nb::dict>(d["back"], "back", "a dict")) : m.front;
  std::string es = d.contains("emission_sampling")
                       ? as<std::string>(d["emission_sampling"], "emission_sampling", "a string")
                       : "BOTH";
  if (es == "NONE") m.emission_sampling = kEmitNone;
  else if (es == "FRONT") m.emission_sampling = kEmitFront;
  else if (es == "BACK") m.emission_sampling = kEmitBack;
  else m.emission_sampling = kEmitBoth;  // BOTH and AUTO (sides without emission never contribute)
  if (d.contains("graph") && !d["graph"].is_none()) m.graph = parse_graph(as<nb::dict>(d["graph"], "graph", "a dict"));
  return m;
}

Light parse_light(const nb::dict& d) {
  Light l;
  std::string t = as<std::string>(d["type"], "type", "a string");
  if (t == "POINT") l.type = LightType::Point;
  else if (t == "SPOT") l.type = LightType::Spot;
  else if (t == "SUN") l.type = LightType::Sun;
  else if (t == "RECT") l.type = LightType::Rect;
  else if (t == "ELLIPSE") l.type = LightType::Ellipse;
  else throw std::invalid_argument("unknown light type '" + t + "'");
  l.L = get_v(d, "L", Vec3(0));
  l.pos = get_v(d, "pos", Vec3(0));
  l.axis_u = get_v(d, "axis_u", Vec3(0.5f, 0, 0));
  l.axis_v = get_v(d, "axis_v", Vec3(0, 0.5f, 0));
  l.n = normalize(get_v(d, "n", Vec3(0, 0, -1)));
  l.radius = std::max(0.0f, get_f(d, "radius", 0));
  l.cos_spread = get_f(d, "cos_spread", 1);
  l.spot_cos = get_f(d, "spot_cos", -1);
  l.spot_smooth = get_f(d, "spot_smooth", 0);
  l.visible_camera = !d.contains("visible_camera") || as<bool>(d["visible_camera"], "visible_camera", "a bool");
  if (l.type == LightType::Rect) l.area = 4 * length(cross(l.axis_u, l.axis_v));
  if (l.type == LightType::Ellipse) l.area = kPi * length(cross(l.axis_u, l.axis_v));
  if (!is_finite(l.L) || !is_finite(l.pos) || !is_finite(l.n))
    throw std::invalid_argument("light with non-finite parameters");
  return l;
}

void apply_window(nb::handle window, const char* key, Camera* cam) {
  auto w = as<std::vector<int>>(window, key, "4 integers (x, y, width, height)");
  if (w.size() != 4) throw std::invalid_argument(std::string("'") + key + "' must be (x, y, width, height)");
  if (w[2] <= 0 || w[3] <= 0 || w[0] < 0 || w[1] < 0 || w[0] + w[2] > cam->width || w[1] + w[3] > cam->height)
    throw std::invalid_argument("render window " + std::to_string(w[2]) + "x" + std::to_string(w[3]) + " at (" +
                                std::to_string(w[0]) + ", " + std::to_string(w[1]) + ") is not inside the " +
                                std::to_string(cam->width) + "x" + std::to_string(cam->height) + " frame");
  cam->set_window(w[0], w[1], w[2], w[3]);
}

Camera parse_camera(const nb::dict& d) {
  Camera c;
  float m[16];
  get_m4(d, "cam_to_world", m);
  for (int i = 0; i < 12; ++i) c.cam_to_world.m[i] = m[i];
  get_m4(d, "inv_proj", c.inv_proj);
  c.ortho = d.contains("ortho") && as<bool>(d["ortho"], "ortho", "a bool");
  c.clip_start = get_f(d, "clip_start", 1e-4f);
  c.clip_end = get_f(d, "clip_end", 1e30f);
  c.width = get_i(d, "width", 0);
  c.height = get_i(d, "height", 0);
  if (d.contains("window") && !d["window"].is_none()) apply_window(d["window"], "window", &c);  // a render region
  // Panoramic projection and thin lens: optional keys (the viewport's region cameras have neither).
  std::string pano =
      d.contains("panorama") ? as<std::string>(d["panorama"], "panorama", "a string") : std::string("NONE");
  if (pano == "EQUIRECTANGULAR") c.panorama = Panorama::Equirectangular;
  else if (pano == "FISHEYE_EQUIDISTANT") c.panorama = Panorama::FisheyeEquidistant;
  else if (pano == "FISHEYE_EQUISOLID") c.panorama = Panorama::FisheyeEquisolid;
  else if (pano != "NONE") throw std::invalid_argument("unsupported panorama type '" + pano + "'");
  c.longitude_min = get_f(d, "longitude_min", c.longitude_min);
  c.longitude_max = get_f(d, "longitude_max", c.longitude_max);
  c.latitude_min = get_f(d, "latitude_min", c.latitude_min);
  c.latitude_max = get_f(d, "latitude_max", c.latitude_max);
  c.fisheye_fov = get_f(d, "fisheye_fov", c.fisheye_fov);
  c.fisheye_lens = get_f(d, "fisheye_lens", c.fisheye_lens);
  c.sensor_width = get_f(d, "sensor_width", c.sensor_width);
  c.sensor_height = get_f(d, "sensor_height", c.sensor_height);
  c.shift_x = get_f(d, "shift_x", 0);
  c.shift_y = get_f(d, "shift_y", 0);
  c.aperture_size = get_f(d, "aperture_size", 0);
  if (!std::isfinite(c.aperture_size) || c.aperture_size < 0) c.aperture_size = 0;
  c.focal_distance = get_f(d, "focal_distance", c.focal_distance);
  c.blades = get_i(d, "aperture_blades", 0);
  c.blades_rotation = get_f(d, "aperture_rotation", 0);
  c.aperture_ratio = get_f(d, "aperture_ratio", 1);
  return c;
}

}  // namespace vxpg::binding
