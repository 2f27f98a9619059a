// The shader graph's mode table (graph_modes.h) for the exporter, and its decoder for the tests.
#include "binding.h"

#include "../graph_modes.h"

namespace vxpg::binding {

namespace {

nb::dict graph_modes_dict() {
  nb::dict enums, ops;
  for (const ModeEnum& e : graph_mode_enums()) {
    nb::list values;
    for (const char* v : e.values) values.append(v);
    enums[e.name] = values;
  }
  for (const OpModes& o : graph_mode_layouts()) {
    nb::list fields;
    for (const ModeField& f : o.fields) {
      nb::dict fd;
      fd["name"] = f.name;
      fd["shift"] = f.shift;
      fd["bits"] = f.bits;
      fd["values"] = f.values ? nb::object(nb::str(f.values)) : nb::none();
      fields.append(fd);
    }
    ops[o.name] = fields;
  }
  nb::dict d;
  d["enums"] = enums;
  d["ops"] = ops;
  return d;
}

// A mode read back field by field as the evaluator reads it: enumerations by name.
nb::dict decode_mode(const std::string& op_name, int mode) {
  GOp op;
  if (!graph_op_from_name(op_name, &op)) throw std::invalid_argument("unknown shader graph op '" + op_name + "'");
  std::string bad = check_mode(op, mode);
  if (!bad.empty()) throw std::invalid_argument(bad);
  nb::dict d;
  for (const ModeField& f : graph_mode_layouts()[size_t(op)].fields) {
    int v = f.of(mode);
    if (!f.values) {
      d[f.name] = v;
      continue;
    }
    for (const ModeEnum& e : graph_mode_enums())
      if (std::string(e.name) == f.values) d[f.name] = e.values[size_t(v)];
  }
  return d;
}

}  // namespace

void bind_graph_modes(nb::module_& m) {
  m.def("graph_modes", &graph_modes_dict,
        "The shader graph's op names and mode layouts: {'ops': {op: [field dicts (name, shift, bits, values)]}, "
        "'enums': {name: [value names, in value order]}}; values names the enumeration a field indexes, None for "
        "an integer or a flag. The exporter packs modes from this table.");
  m.def("_graph_mode_decode", &decode_mode, "op"_a, "mode"_a,
        "Test hook: an op's mode read back field by field as the evaluator reads it (ValueError if invalid).");
}

}  // namespace vxpg::binding
