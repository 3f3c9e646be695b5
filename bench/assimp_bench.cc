// FBX and glTF import + encoding against BVH's on the same takes: the first
// N real CMU BVH takes ($MS_CMU_DATA, else ../shared/data/cmu beside the
// source tree) are written as ASCII FBX and .glb with assimp's exporter
// (assimp_writer.h) into a scratch folder, then each form is read from
// memory and encoded (CanonicalFeatures, as `motionsearch index` does),
// best of R rounds. Prints seconds and the ratios to BVH (docs/import.md).
//   bench/assimp_bench [N=20] [R=3]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <tuple>
#include <string>
#include <vector>

#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/scene.h>

#include "absl/strings/str_cat.h"
#include "common/body/rig_map.h"
#include "common/import/assimp_reader.h"
#include "common/import/assimp_writer.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/library/params.h"
#include "common/library/segment_vectors.h"
#include "common/util/files.h"
#include "common/util/scratch_dir.h"

namespace motionsearch {
namespace {

struct Take {
  std::string bvh, fbx, glb;  // the bytes of each form
  std::string name;
};

// Encodes a motion as the index does; returns false (and says why) on error.
bool Encode(const Motion& motion, const IndexParams& params, int64_t* rows) {
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion.skeleton, {});
  if (!rig.ok()) {
    std::fprintf(stderr, "%s: %s\n", motion.id.c_str(), std::string(rig.status().message()).c_str());
    return false;
  }
  *rows += CanonicalFeatures(motion, *rig, params).rows();
  return true;
}

// The best of `rounds` timings of `f` over every take, in seconds.
double BestOf(int rounds, const std::function<bool()>& f) {
  double best = 1e300;
  for (int r = 0; r < rounds; ++r) {
    const auto start = std::chrono::steady_clock::now();
    if (!f()) std::exit(1);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return best;
}

int Run(int n, int rounds) {
  const char* env = std::getenv("MS_CMU_DATA");
  const std::string dir = env != nullptr && *env != '\0' ? env : MS_SOURCE_DIR "/../shared/data/cmu";
  absl::StatusOr<std::vector<std::string>> paths = FindMotionFiles({dir});
  if (!paths.ok()) {
    std::fprintf(stderr, "CMU data not found at %s (set MS_CMU_DATA): %s\n", dir.c_str(),
                 std::string(paths.status().message()).c_str());
    return 1;
  }
  absl::StatusOr<std::unique_ptr<ScratchDir>> scratch = ScratchDir::Create("assimp-bench");
  if (!scratch.ok()) return 1;
  std::vector<Take> takes;
  int64_t frames = 0;
  for (const std::string& path : *paths) {
    if (static_cast<int>(takes.size()) >= n) break;
    if (std::filesystem::path(path).extension() != ".bvh" || path.find("iclone") != std::string::npos) continue;
    absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 30);
    absl::StatusOr<Motion> motion = text.ok() ? ParseBvh(*text, path) : text.status();
    if (!motion.ok()) return 1;
    Take take;
    take.name = std::filesystem::path(path).stem().string();
    take.bvh = *text;
    for (auto [format, ext, out] : {std::tuple{AssimpExportFormat::kFbxAscii, ".fbx", &take.fbx},
                                    std::tuple{AssimpExportFormat::kGlb, ".glb", &take.glb}}) {
      const std::string file = absl::StrCat((*scratch)->path(), "/", take.name, ext);
      if (absl::Status s = WriteAssimpFile(*motion, file, format); !s.ok()) {
        std::fprintf(stderr, "%s\n", s.ToString().c_str());
        return 1;
      }
      *out = *ReadFileToString(file, int64_t{1} << 30);
    }
    frames += motion->num_frames;
    takes.push_back(std::move(take));
  }
  const IndexParams params;
  int64_t rows = 0;
  auto bvh = [&] {
    for (const Take& t : takes) {
      absl::StatusOr<Motion> m = ParseBvh(t.bvh, t.name + ".bvh");
      if (!m.ok() || !Encode(*m, params, &rows)) return false;
    }
    return true;
  };
  auto assimp = [&](bool fbx) {
    return [&, fbx] {
      for (const Take& t : takes) {
        absl::StatusOr<Motion> m = OnlyTake(ParseAssimp(fbx ? t.fbx : t.glb, t.name + (fbx ? ".fbx" : ".glb")), t.name);
        if (!m.ok()) {
          std::fprintf(stderr, "%s\n", m.status().ToString().c_str());
          return false;
        }
        if (!Encode(*m, params, &rows)) return false;
      }
      return true;
    };
  };
  const double t_bvh = BestOf(rounds, bvh);
  const double t_fbx = BestOf(rounds, assimp(true));
  const double t_glb = BestOf(rounds, assimp(false));
  // assimp's own share: its ReadFileFromMemory of each FBX, nothing of ours.
  const double t_fbx_assimp = BestOf(rounds, [&] {
    for (const Take& t : takes) {
      Assimp::Importer importer;
      importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_PRESERVE_PIVOTS, false);
      if (importer.ReadFileFromMemory(t.fbx.data(), t.fbx.size(), 0, "fbx") == nullptr) return false;
    }
    return true;
  });
  int64_t bytes_bvh = 0, bytes_fbx = 0, bytes_glb = 0;
  for (const Take& t : takes) {
    bytes_bvh += t.bvh.size();
    bytes_fbx += t.fbx.size();
    bytes_glb += t.glb.size();
  }
  std::printf("%zu CMU takes, %lld frames; import + encoding, best of %d:\n", takes.size(),
              static_cast<long long>(frames), rounds);
  std::printf("  BVH        %7.3f s  (%5.1f MB)\n", t_bvh, bytes_bvh / 1e6);
  std::printf("  FBX ASCII  %7.3f s  (%5.1f MB)  %.2fx BVH\n", t_fbx, bytes_fbx / 1e6, t_fbx / t_bvh);
  std::printf("    of which assimp's ReadFile %7.3f s\n", t_fbx_assimp);
  std::printf("  glTF .glb  %7.3f s  (%5.1f MB)  %.2fx BVH\n", t_glb, bytes_glb / 1e6, t_glb / t_bvh);
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 20;
  const int rounds = argc > 2 ? std::atoi(argv[2]) : 3;
  return motionsearch::Run(n > 0 ? n : 20, rounds > 0 ? rounds : 3);
}
