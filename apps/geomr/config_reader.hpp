#pragma once
// The one strict reader of GeoMR's configuration files: YAML through yaml-cpp (which reads JSON
// too), every key known, every value checked, errors "FILE:LINE: message" as InputErrors. Used by
// the scene file of `geomr render` and the `--config` file of `geomr condition`.

#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <Eigen/Core>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/error.hpp"
#include "geomr/normals/plane_blended_normals.hpp"

namespace geomr::cli {

/// Parses `path`. Throws InputError "<kind> 'PATH' does not exist", "PATH:LINE: not valid YAML
/// (...)" or "<kind> 'PATH' cannot be read: ...".
YAML::Node loadYamlFile(const std::string& path, const std::string& kind);

/// A YAML mapping whose keys must all be read; finish() rejects the rest. `what` names the
/// mapping in messages ("objects[0]", "conditioning.filter").
class YamlMap {
 public:
  YamlMap(const YAML::Node& node, std::string file, std::string what);

  [[noreturn]] void fail(const YAML::Node& at, const std::string& message) const;
  /// Marks `key` known; true when present.
  bool has(const char* key);
  /// Marks `key` known and returns its node (null when absent).
  YAML::Node node(const char* key);
  /// The mapping under `key` (which must be one), named what.key.
  YamlMap child(const char* key);

  /// Reads `key` into `out` when present; `expected` names the type in the message. Integers
  /// may be written as integral numbers (8.0, as JSON writers do), never as 8.5.
  template <typename T>
  bool read(const char* key, T& out, const char* expected) {
    if (!has(key)) return false;
    const YAML::Node n = mNode[key];
    try {
      out = n.as<T>();
      return true;
    } catch (const YAML::Exception&) {
    }
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      double d = 0.0;
      if (YAML::convert<double>::decode(n, d) && std::isfinite(d) && d == std::trunc(d) &&
          d >= static_cast<double>(std::numeric_limits<T>::min()) &&
          d <= static_cast<double>(std::numeric_limits<T>::max())) {
        out = static_cast<T>(d);
        return true;
      }
    }
    fail(n, mWhat + "." + key + ": expected " + expected);
  }
  /// A finite number in [lo, hi].
  bool number(const char* key, float& out, float lo, float hi);
  bool vec3(const char* key, Eigen::Vector3f& out);
  bool vec2(const char* key, Eigen::Vector2f& out);
  /// Throws for every key that was not read.
  void finish() const;

  const YAML::Node& self() const { return mNode; }
  const std::string& file() const { return mFile; }
  const std::string& what() const { return mWhat; }

 private:
  YAML::Node mNode;
  std::string mFile, mWhat;
  std::set<std::string> mKnown;
};

/// The options of the depth conditioner (docs/design.md section 3) from `m`, whose keys are:
///   map_to_color: true
///   crop:   {enabled: true, coverage: 0.98, rect: [x, y, w, h]}
///   holes:  {enabled: true, max_area: 600, radius: 3, color_sigma: 12}
///   filter: {enabled: true, radius: 8, eps: 1e-4, subsample: 1, guide: depth}   # or color
/// Every key is optional; `o` keeps its values for the missing ones. Calls m.finish().
void readConditioning(YamlMap& m, DepthConditionerOptions& o);

/// The options of the plane-blended normals (docs/design.md section 4) from `m`:
///   method: central_difference        # or least_squares
///   radius: 3                         # pixels
///   smoothing: 3                      # pixels (central_difference)
///   jump_base: 0.02                   # metres
///   jump_per_metre: 0.04              # metres per metre of depth
///   planes:   {detect_every: 10, min_inliers: 3000, max_planes: 16}
///   blending: {mode: angle_weighted, exponent: 12, rnm_radius: 7, snap_near_edges: -1}
/// Every key is optional. Calls m.finish().
void readNormals(YamlMap& m, PlaneBlendedNormalsOptions& o);

/// The `--config` file of `geomr condition`: the keys of readConditioning() at the top level,
/// YAML or JSON. Defaults for an empty path.
DepthConditionerOptions readConditionConfig(const std::string& path);

}  // namespace geomr::cli
