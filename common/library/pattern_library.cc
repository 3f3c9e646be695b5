#include "common/library/pattern_library.h"

#include <algorithm>
#include <cmath>

#include <flann/flann.hpp>

#include "absl/strings/str_cat.h"
#include "common/body/features.h"
#include "common/storage/record_file.h"
#include "common/library/salience.h"

namespace motionsearch {

namespace {

// Slots per node are the same for every kind; each slot's value is one point
// of the chordal metric (features.h), so degrees mean the same for both.
int SlotsOf(BodyNode node) {
  constexpr FeatureKind kAny = FeatureKind::kBoneDirections;
  return NodeColumns(node, kAny).count / ValuesPerSlot(kAny);
}

}  // namespace

double DegreesToFeatureDistance(double degrees, int length, BodyNode node) {
  const double chord = 2 * std::sqrt(2.0) * std::sin(degrees * M_PI / 360);
  return chord * std::sqrt(static_cast<double>(length) * SlotsOf(node));
}

double FeatureDistanceToDegrees(double distance, int length, BodyNode node) {
  const double chord = distance / std::sqrt(static_cast<double>(length) * SlotsOf(node));
  return 2 * std::asin(std::min(1.0, chord / (2 * std::sqrt(2.0)))) * 360 / (2 * M_PI);
}

namespace {

constexpr char kLibraryKind[] = "library";
// Bounds on what a library file may declare, so a corrupt count cannot make
// us allocate without limit.
constexpr uint32_t kMaxDims = 100000;
constexpr uint32_t kMaxPatterns = 65535;
// Version 2 added the pattern counts; an older library cannot weigh
// patterns by frequency, so it is refused with a hint rather than guessed at.
constexpr uint32_t kFirstVersionWithCounts = 2;

void WritePca(const Pca& pca, ByteWriter* w) {
  w->U32(static_cast<uint32_t>(pca.input_dims()));
  w->U32(static_cast<uint32_t>(pca.output_dims()));
  w->Floats(pca.mean.data(), pca.mean.size());
  w->Floats(pca.components.data(), pca.components.size());  // column-major d x k
  w->Floats(pca.variances.data(), pca.variances.size());
  w->F64(pca.total_variance);
}

bool ReadPca(ByteReader* r, Pca* pca) {
  uint32_t d = 0, k = 0;
  if (!r->U32(&d, "PCA input dims") || !r->U32(&k, "PCA output dims")) return false;
  if (d == 0 || d > kMaxDims || k == 0 || k > d) return r->Fail(absl::StrCat("PCA dims ", d, " x ", k, " out of range"));
  if (static_cast<uint64_t>(d) * (k + 1) * 4 > r->remaining()) return r->Fail("PCA larger than its section");
  pca->mean.resize(d);
  pca->components.resize(d, k);
  pca->variances.resize(k);
  return r->Floats(pca->mean.data(), d, "PCA mean") && r->Floats(pca->components.data(), size_t{d} * k, "PCA components") &&
         r->Floats(pca->variances.data(), k, "PCA variances") && r->F64(&pca->total_variance, "PCA total variance");
}

std::string SerializeNode(const NodeModel& m) {
  ByteWriter w;
  WritePca(m.frame_pca, &w);
  w.U32(static_cast<uint32_t>(m.reference_length));
  WritePca(m.segment_pca, &w);
  w.U32(static_cast<uint32_t>(m.patterns.rows()));
  w.U32(static_cast<uint32_t>(m.patterns.cols()));
  w.Floats(m.patterns.data(), m.patterns.size());
  for (uint32_t c : m.pattern_counts) w.U32(c);
  return w.Take();
}

// K counts, each at least 1, and nothing after them.
bool ReadPatternCounts(ByteReader* r, uint32_t k, std::vector<uint32_t>* counts) {
  if (uint64_t{k} * 4 != r->remaining()) {
    return r->Fail(absl::StrCat("expected ", k, " pattern counts (", uint64_t{k} * 4, " bytes) after the patterns, found ",
                                r->remaining(), " bytes"));
  }
  counts->resize(k);
  for (uint32_t p = 0; p < k; ++p) {
    if (!r->U32(&(*counts)[p], "pattern count")) return false;
    if ((*counts)[p] == 0) return r->Fail(absl::StrCat("pattern ", p, " has count 0 (every pattern holds a segment)"));
  }
  return true;
}

absl::Status ParseNode(absl::string_view bytes, const std::string& where, NodeModel* m) {
  ByteReader r(bytes, where);
  uint32_t length = 0, k = 0, p = 0;
  if (ReadPca(&r, &m->frame_pca) && r.U32(&length, "reference length") && ReadPca(&r, &m->segment_pca) &&
      r.U32(&k, "pattern count") && r.U32(&p, "pattern dims")) {
    if (k == 0 || k > kMaxPatterns || p != static_cast<uint32_t>(m->segment_pca.output_dims())) {
      r.Fail(absl::StrCat(k, " patterns of ", p, " dims do not fit the segment projection"));
    } else if (static_cast<uint64_t>(k) * p * 4 > r.remaining()) {
      r.Fail("patterns larger than their section");
    } else {
      m->reference_length = static_cast<int>(length);
      m->patterns.resize(k, p);
      if (r.Floats(m->patterns.data(), size_t{k} * p, "patterns")) ReadPatternCounts(&r, k, &m->pattern_counts);
    }
  }
  return r.status();
}

std::string NodeSection(BodyNode n) { return absl::StrCat("node/", NodeName(n)); }

}  // namespace

// One exact kd-tree per node. FLANN keeps pointers into `data`, so the
// points are owned here, not borrowed from the models.
struct PatternLibrary::KdTrees {
  struct Tree {
    std::vector<float> data;
    int dims = 0;
    std::unique_ptr<flann::Index<flann::L2<float>>> index;
  };
  std::array<Tree, kNumBodyNodes> trees;
};

PatternLibrary::PatternLibrary() = default;
PatternLibrary::PatternLibrary(PatternLibrary&&) noexcept = default;
PatternLibrary& PatternLibrary::operator=(PatternLibrary&&) noexcept = default;
PatternLibrary::~PatternLibrary() = default;

absl::StatusOr<PatternLibrary> PatternLibrary::Create(const IndexParams& params,
                                                      std::array<NodeModel, kNumBodyNodes> nodes) {
  RecordFile file;
  file.kind = kLibraryKind;
  file.sections.push_back({"params", IndexParamsToJson(params)});
  for (int i = 0; i < kNumBodyNodes; ++i) file.sections.push_back({NodeSection(NodeAt(i)), SerializeNode(nodes[i])});
  std::string bytes = SerializeRecordFile(file);
  return Assemble(params, std::move(nodes), std::move(bytes));
}

absl::StatusOr<PatternLibrary> PatternLibrary::Assemble(const IndexParams& params,
                                                        std::array<NodeModel, kNumBodyNodes> nodes, std::string bytes) {
  PatternLibrary lib;
  lib.params_ = params;
  lib.nodes_ = std::move(nodes);
  lib.bytes_ = std::move(bytes);
  lib.id_ = ContentHash(lib.bytes_);
  if (absl::Status st = lib.Derive(); !st.ok()) return st;
  return lib;
}

absl::StatusOr<PatternLibrary> PatternLibrary::Load(const std::string& path) {
  // The file's own bytes give the id: no need to serialize what was just read.
  absl::StatusOr<std::string> bytes = ReadFileToString(path, kMaxRecordFileBytes);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<RecordFile> file = ParseRecordFile(*bytes, path, kLibraryKind);
  if (!file.ok()) return file.status();
  if (file->version < kFirstVersionWithCounts) {
    return absl::FailedPreconditionError(absl::StrCat(path, ": a library of format version ", file->version,
                                                      " has no pattern counts (added in version ",
                                                      kFirstVersionWithCounts, "); rebuild the index"));
  }
  const RecordSection* params_section = file->Find("params");
  if (params_section == nullptr) return absl::DataLossError(absl::StrCat(path, ": no 'params' section"));
  absl::StatusOr<IndexParams> params = ParseLibraryParamsJson(params_section->bytes, absl::StrCat(path, " params"));
  if (!params.ok()) return absl::DataLossError(params.status().message());
  std::array<NodeModel, kNumBodyNodes> nodes;
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const std::string name = NodeSection(NodeAt(i));
    const RecordSection* s = file->Find(name);
    if (s == nullptr) return absl::DataLossError(absl::StrCat(path, ": no '", name, "' section"));
    if (absl::Status st = ParseNode(s->bytes, absl::StrCat(path, " section '", name, "'"), &nodes[i]); !st.ok()) return st;
  }
  absl::StatusOr<PatternLibrary> lib = Assemble(*params, std::move(nodes), *std::move(bytes));
  if (!lib.ok()) return absl::DataLossError(absl::StrCat(path, ": ", lib.status().message()));
  return lib;
}

absl::Status PatternLibrary::Save(const std::string& path) const { return WriteFileAtomically(path, bytes_); }

absl::Status PatternLibrary::Derive() {
  trees_ = std::make_unique<KdTrees>();
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const NodeModel& m = nodes_[i];
    const int k = static_cast<int>(m.patterns.rows()), p = static_cast<int>(m.patterns.cols());
    if (k == 0 || p != m.segment_pca.output_dims() || m.reference_length < 1 ||
        m.segment_pca.input_dims() != m.reference_length * m.frame_pca.output_dims() ||
        m.frame_pca.input_dims() != NodeColumns(NodeAt(i), params_.features).count) {
      return absl::InvalidArgumentError(absl::StrCat("node ", NodeName(NodeAt(i)), ": inconsistent model dimensions"));
    }
    if (m.pattern_counts.size() != static_cast<size_t>(k) ||
        std::find(m.pattern_counts.begin(), m.pattern_counts.end(), 0u) != m.pattern_counts.end()) {
      return absl::InvalidArgumentError(absl::StrCat("node ", NodeName(NodeAt(i)), ": ", m.pattern_counts.size(),
                                                     " pattern counts for ", k, " patterns (each at least 1)"));
    }
    salience_[i] = PatternSalience(m.pattern_counts);
    // Dissimilarity map: pairwise Euclidean distances scaled by the largest.
    std::vector<float>& map = maps_[i];
    map.assign(static_cast<size_t>(k) * k, 0.f);
    float largest = 0;
    for (int a = 0; a < k; ++a) {
      for (int b = a + 1; b < k; ++b) {
        const float d = (m.patterns.row(a) - m.patterns.row(b)).norm();
        map[static_cast<size_t>(a) * k + b] = map[static_cast<size_t>(b) * k + a] = d;
        largest = std::max(largest, d);
      }
    }
    if (largest > 0) {
      for (float& d : map) d /= largest;
    }
    KdTrees::Tree& tree = trees_->trees[i];
    tree.dims = p;
    tree.data.assign(m.patterns.data(), m.patterns.data() + m.patterns.size());
    flann::Matrix<float> points(tree.data.data(), k, p);
    tree.index = std::make_unique<flann::Index<flann::L2<float>>>(points, flann::KDTreeSingleIndexParams(8));
    tree.index->buildIndex();
  }
  return absl::OkStatus();
}

int PatternLibrary::NearestPattern(BodyNode n, const float* segment_vector) const {
  const KdTrees::Tree& tree = trees_->trees[NodeIndex(n)];
  int index = 0;
  float distance = 0;
  flann::Matrix<float> query(const_cast<float*>(segment_vector), 1, tree.dims);
  flann::Matrix<int> indices(&index, 1, 1);
  flann::Matrix<float> distances(&distance, 1, 1);
  flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED);
  search.cores = 1;
  tree.index->knnSearch(query, indices, distances, 1, search);
  return index;
}

}  // namespace motionsearch
