// The repository's takes as the page lists them (GET /api/motions): read
// from the cluster with ListMotions, page after page, and kept for
// `max_age`, so that paging and filtering through tens of thousands of takes
// costs one cluster read every few seconds, not one per request. A read that
// fails is not kept: the next request tries again. Thread-safe.
#ifndef MOTIONSEARCH_WEB_SERVER_MOTION_LIST_H_
#define MOTIONSEARCH_WEB_SERVER_MOTION_LIST_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "motionsearch/v1/motionsearch.pb.h"
#include "web/server/backend.h"

namespace motionsearch::web {

struct MotionFilter {
  std::string q;  // a case-insensitive substring of the id; "" for any
  std::optional<double> min_duration_s, max_duration_s;
  std::optional<int> shard;
};

// What the list shows as a take's length: frames / fps (docs/web.md).
double DurationSeconds(const v1::MotionInfo& info);

struct MotionPage {
  int total = 0;         // takes that pass the filter
  bool partial = false;  // some shard did not answer when the list was read
  std::vector<v1::MotionInfo> motions;
};

// Every take, by id ascending, and whether the read was partial.
struct MotionSnapshot {
  std::vector<v1::MotionInfo> motions;
  bool partial = false;
};

class MotionList {
 public:
  static constexpr absl::Duration kDefaultMaxAge = absl::Seconds(5);
  // `backend` is not owned and must outlive the list.
  explicit MotionList(const Backend* backend, absl::Duration max_age = kDefaultMaxAge)
      : backend_(backend), max_age_(max_age) {}

  // The takes that pass `filter`, from `offset`, at most `limit` of them.
  absl::StatusOr<MotionPage> Page(const MotionFilter& filter, int offset, int limit);
  // One take's entry; nullopt for an id the repository does not hold.
  absl::StatusOr<std::optional<v1::MotionInfo>> Find(const std::string& id);

 private:
  // The kept list, read again first when older than max_age_.
  absl::StatusOr<std::shared_ptr<const MotionSnapshot>> Current();
  absl::StatusOr<std::shared_ptr<const MotionSnapshot>> ReadAll() const;

  const Backend* const backend_;
  const absl::Duration max_age_;
  absl::Mutex mu_;  // held while reading, so that concurrent requests share one read
  std::shared_ptr<const MotionSnapshot> snapshot_ ABSL_GUARDED_BY(mu_);
  absl::Time read_at_ ABSL_GUARDED_BY(mu_);
};

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_MOTION_LIST_H_
