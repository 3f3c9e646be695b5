#include "web/server/motion_list.h"

#include <algorithm>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"

namespace motionsearch::web {
namespace {

// ListMotions' largest page: a repository of 100,000 takes is ten calls.
constexpr int kListPageSize = 10000;

bool Passes(const v1::MotionInfo& info, const MotionFilter& filter, const std::string& lower_q) {
  if (!lower_q.empty() && !absl::StrContains(absl::AsciiStrToLower(info.id()), lower_q)) return false;
  if (filter.shard && info.shard() != *filter.shard) return false;
  const double duration = DurationSeconds(info);
  if (filter.min_duration_s && duration < *filter.min_duration_s) return false;
  if (filter.max_duration_s && duration > *filter.max_duration_s) return false;
  return true;
}

}  // namespace

double DurationSeconds(const v1::MotionInfo& info) { return info.fps() > 0 ? info.num_frames() / info.fps() : 0.0; }

absl::StatusOr<std::shared_ptr<const MotionSnapshot>> MotionList::ReadAll() const {
  auto snapshot = std::make_shared<MotionSnapshot>();
  v1::ListMotionsRequest request;
  request.set_page_size(kListPageSize);
  do {
    absl::StatusOr<v1::ListMotionsResponse> page = backend_->ListMotions(request);
    if (!page.ok()) return page.status();
    for (v1::MotionInfo& m : *page->mutable_motions()) {
      m.clear_source_path();  // never shown to the page
      snapshot->motions.push_back(std::move(m));
    }
    snapshot->partial = snapshot->partial || page->partial();
    request.set_page_token(page->next_page_token());
  } while (!request.page_token().empty());
  return snapshot;
}

absl::StatusOr<std::shared_ptr<const MotionSnapshot>> MotionList::Current() {
  absl::MutexLock lock(&mu_);
  if (snapshot_ != nullptr && absl::Now() - read_at_ < max_age_) return snapshot_;
  absl::StatusOr<std::shared_ptr<const MotionSnapshot>> fresh = ReadAll();
  if (!fresh.ok()) return fresh.status();
  snapshot_ = *std::move(fresh);
  read_at_ = absl::Now();
  return snapshot_;
}

absl::StatusOr<MotionPage> MotionList::Page(const MotionFilter& filter, int offset, int limit) {
  absl::StatusOr<std::shared_ptr<const MotionSnapshot>> snapshot = Current();
  if (!snapshot.ok()) return snapshot.status();
  const std::string lower_q = absl::AsciiStrToLower(filter.q);
  MotionPage page;
  page.partial = (*snapshot)->partial;
  for (const v1::MotionInfo& m : (*snapshot)->motions) {
    if (!Passes(m, filter, lower_q)) continue;
    if (page.total >= offset && static_cast<int>(page.motions.size()) < limit) page.motions.push_back(m);
    ++page.total;
  }
  return page;
}

absl::StatusOr<std::optional<v1::MotionInfo>> MotionList::Find(const std::string& id) {
  absl::StatusOr<std::shared_ptr<const MotionSnapshot>> snapshot = Current();
  if (!snapshot.ok()) return snapshot.status();
  const std::vector<v1::MotionInfo>& motions = (*snapshot)->motions;
  auto it = std::lower_bound(motions.begin(), motions.end(), id,
                             [](const v1::MotionInfo& m, const std::string& key) { return m.id() < key; });
  if (it == motions.end() || it->id() != id) return std::nullopt;
  return *it;
}

}  // namespace motionsearch::web
