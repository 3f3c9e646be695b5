#include "common/library/params.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

using Json = nlohmann::json;

// Reads the keys of `in` into fields, refusing keys no field claims.
class JsonFields {
 public:
  JsonFields(const Json& in, std::string where) : in_(in), where_(std::move(where)) {}

  template <typename T>
  void Field(const char* key, T* value) {
    claimed_.push_back(key);
    if (!status_.ok() || !in_.contains(key)) return;
    try {
      *value = in_.at(key).get<T>();
    } catch (const Json::exception&) {
      Fail(absl::StrCat("'", key, "' has the wrong type (found ", in_.at(key).dump(), ")"));
    }
  }
  template <typename T>
  void FieldUnlessDefault(const char* key, T* value, T /*default_value*/) {
    Field(key, value);
  }
  void Levels(const char* key, std::array<double, 5>* value) {
    std::array<double, 4> levels = {(*value)[1], (*value)[2], (*value)[3], (*value)[4]};
    Field(key, &levels);
    for (int i = 0; i < 4; ++i) (*value)[i + 1] = levels[i];
  }
  void Kind(const char* key, FeatureKind* value) {
    std::string name = std::string(FeatureKindName(*value));
    Field(key, &name);
    if (!status_.ok()) return;
    if (std::optional<FeatureKind> kind = FeatureKindFromName(name)) {
      *value = *kind;
    } else {
      Fail(absl::StrCat("'", key, "' must be \"joint_angles\" or \"bone_directions\" (found \"", name, "\")"));
    }
  }
  const Json* Object(const char* key) {
    claimed_.push_back(key);
    if (!in_.contains(key)) return nullptr;
    if (!in_.at(key).is_object()) {
      Fail(absl::StrCat("'", key, "' must be an object"));
      return nullptr;
    }
    return &in_.at(key);
  }
  void Fail(const std::string& message) {
    if (status_.ok()) status_ = absl::InvalidArgumentError(absl::StrCat(where_, ": ", message));
  }
  absl::Status Finish() {
    for (const auto& [key, unused] : in_.items()) {
      if (std::find(claimed_.begin(), claimed_.end(), key) == claimed_.end()) Fail(absl::StrCat("unknown key '", key, "'"));
    }
    return status_;
  }

 private:
  const Json& in_;
  std::string where_;
  std::vector<std::string> claimed_;
  absl::Status status_;
};

template <typename Visitor>
void VisitSegmenter(Visitor& v, PpcaSegmenterParams* p) {
  v.Field("window", &p->window);
  v.Field("step", &p->step);
  v.Field("min_length", &p->min_length);
  v.Field("max_length", &p->max_length);
  v.Field("variance_kept", &p->variance_kept);
  v.Field("min_variance", &p->min_variance);
}

template <typename Visitor>
void VisitKMeans(Visitor& v, AdaptiveKMeansParams* p) {
  v.Field("initial_k", &p->initial_k);
  v.Field("growth", &p->growth);
  v.Field("max_k", &p->max_k);
  v.Field("max_iterations", &p->max_iterations);
}

template <typename Visitor>
void VisitTop(Visitor& v, IndexParams* p) {
  v.Kind("features", &p->features);
  v.Field("canonical_fps", &p->canonical_fps);
  v.Field("frame_variance_kept", &p->frame_variance_kept);
  v.Field("frame_max_dims", &p->frame_max_dims);
  v.Levels("segment_threshold", &p->segment_threshold);
  v.Field("segment_variance_kept", &p->segment_variance_kept);
  v.Field("segment_max_dims", &p->segment_max_dims);
  v.Levels("cluster_max_error", &p->cluster_max_error);
  v.Field("max_library_segments", &p->max_library_segments);
  v.Field("seed", &p->seed);
  v.FieldUnlessDefault("library_sample_frames", &p->library_sample_frames, IndexParams::kDefaultLibrarySampleFrames);
}

// Writes the same fields VisitTop and friends read.
struct JsonWriter {
  Json* out;
  template <typename T>
  void Field(const char* key, T* value) {
    (*out)[key] = *value;
  }
  // A key added after libraries were first written: left out at its default,
  // so those libraries' bytes do not change.
  template <typename T>
  void FieldUnlessDefault(const char* key, T* value, T default_value) {
    if (*value != default_value) (*out)[key] = *value;
  }
  void Kind(const char* key, FeatureKind* value) { (*out)[key] = std::string(FeatureKindName(*value)); }
  void Levels(const char* key, std::array<double, 5>* value) {
    (*out)[key] = std::array<double, 4>{(*value)[1], (*value)[2], (*value)[3], (*value)[4]};
  }
};

absl::Status Check(bool ok, const char* what) {
  return ok ? absl::OkStatus() : absl::InvalidArgumentError(absl::StrCat("index parameters: ", what));
}

}  // namespace

absl::Status ValidateIndexParams(const IndexParams& p) {
  const PpcaSegmenterParams& s = p.segmenter;
  const AdaptiveKMeansParams& k = p.kmeans;
  for (const absl::Status& st : {
           Check(p.canonical_fps >= 1 && p.canonical_fps <= 1000, "canonical_fps must be in [1, 1000]"),
           Check(p.frame_variance_kept > 0 && p.frame_variance_kept <= 1, "frame_variance_kept must be in (0, 1]"),
           Check(p.frame_max_dims >= 1 && p.frame_max_dims <= 256, "frame_max_dims must be in [1, 256]"),
           Check(p.segment_variance_kept > 0 && p.segment_variance_kept <= 1,
                 "segment_variance_kept must be in (0, 1]"),
           Check(p.segment_max_dims >= 1 && p.segment_max_dims <= 256, "segment_max_dims must be in [1, 256]"),
           Check(s.window >= 1 && s.step >= 1, "segmenter window and step must be at least 1"),
           Check(s.min_length >= 2 && s.max_length >= s.min_length && s.max_length <= 100000,
                 "segmenter lengths must satisfy 2 <= min_length <= max_length <= 100000"),
           Check(s.variance_kept > 0 && s.variance_kept <= 1, "segmenter variance_kept must be in (0, 1]"),
           Check(s.min_variance > 0, "segmenter min_variance must be positive"),
           Check(k.initial_k >= 1 && k.max_k >= k.initial_k && k.max_k <= 65535,
                 "kmeans must satisfy 1 <= initial_k <= max_k <= 65535"),
           Check(k.growth > 1 && k.growth <= 10, "kmeans growth must be in (1, 10]"),
           Check(k.max_iterations >= 1, "kmeans max_iterations must be at least 1"),
           Check(p.max_library_segments >= 1, "max_library_segments must be at least 1"),
           Check(p.library_sample_frames >= 100 && p.library_sample_frames <= int64_t{1} << 40,
                 "library_sample_frames must be from 100 to 2^40 canonical frames"),
       }) {
    if (!st.ok()) return st;
  }
  for (int level = 1; level <= 4; ++level) {
    if (!(p.segment_threshold[level] >= 0) || !(p.cluster_max_error[level] >= 0)) {
      return absl::InvalidArgumentError("index parameters: thresholds and errors must be >= 0");
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<IndexParams> ParseIndexParamsJson(absl::string_view text, absl::string_view file) {
  Json json = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": expected a JSON object of index parameters"));
  }
  IndexParams p;
  JsonFields top(json, std::string(file));
  VisitTop(top, &p);
  for (auto [key, visit] : {std::pair{"segmenter", 0}, std::pair{"kmeans", 1}}) {
    const Json* sub = top.Object(key);
    if (sub == nullptr) continue;
    JsonFields fields(*sub, absl::StrCat(file, ": ", key));
    if (visit == 0) VisitSegmenter(fields, &p.segmenter);
    if (visit == 1) VisitKMeans(fields, &p.kmeans);
    if (absl::Status st = fields.Finish(); !st.ok()) return st;
  }
  if (absl::Status st = top.Finish(); !st.ok()) return st;
  if (absl::Status st = ValidateIndexParams(p); !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": ", st.message()));
  }
  return p;
}

absl::StatusOr<IndexParams> ParseLibraryParamsJson(absl::string_view text, absl::string_view file) {
  absl::StatusOr<IndexParams> p = ParseIndexParamsJson(text, file);
  if (!p.ok()) return p;
  // Libraries written before the key existed are joint-angle libraries.
  const Json json = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (!json.contains("features")) p->features = FeatureKind::kJointAngles;
  return p;
}

absl::StatusOr<IndexParams> ReadIndexParamsFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 20);
  if (!text.ok()) return text.status();
  return ParseIndexParamsJson(*text, path);
}

std::string IndexParamsToJson(const IndexParams& params) {
  IndexParams p = params;
  Json top, seg, km;
  JsonWriter w{&top}, ws{&seg}, wk{&km};
  VisitTop(w, &p);
  VisitSegmenter(ws, &p.segmenter);
  VisitKMeans(wk, &p.kmeans);
  top["segmenter"] = seg;
  top["kmeans"] = km;
  return top.dump(2);
}

}  // namespace motionsearch
