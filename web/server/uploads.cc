#include "web/server/uploads.h"

#include <filesystem>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/body/rig_map.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/search/take_export.h"
#include "common/util/quote.h"

namespace motionsearch::web {

absl::StatusOr<ReadUpload> ReadUploadedFile(const Upload& upload) {
  absl::StatusOr<Motion> motion = ParseMotionFile(upload.name, upload.content, upload.asf_content);
  if (!motion.ok()) return absl::InvalidArgumentError(motion.status().message());
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(QuoteForError(upload.name), ": ", rig.status().message()));
  ReadUpload out;
  const bool is_bvh = absl::AsciiStrToLower(std::filesystem::path(upload.name).extension().string()) == ".bvh";
  out.bvh = is_bvh ? upload.content : WriteBvh(*motion);
  out.joint_nodes = JointNodeNames(motion->skeleton, *rig);
  out.motion = *std::move(motion);
  return out;
}

std::shared_ptr<const Upload> UploadStore::Add(Upload upload) {
  absl::MutexLock lock(&mu_);
  upload.id = absl::StrCat("u", next_id_++);
  auto kept = std::make_shared<const Upload>(std::move(upload));
  uploads_.push_back(kept);
  bytes_ += kept->bytes();
  while (uploads_.size() > 1 && (static_cast<int>(uploads_.size()) > max_uploads_ || bytes_ > max_bytes_)) {
    bytes_ -= uploads_.front()->bytes();
    uploads_.pop_front();
  }
  return kept;
}

std::shared_ptr<const Upload> UploadStore::Find(const std::string& id) const {
  absl::MutexLock lock(&mu_);
  for (const std::shared_ptr<const Upload>& u : uploads_) {
    if (u->id == id) return u;
  }
  return nullptr;
}

}  // namespace motionsearch::web
