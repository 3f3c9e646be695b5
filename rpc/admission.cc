#include "rpc/admission.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace motionsearch::rpc {
namespace {

std::string Mb(int64_t bytes) { return absl::StrFormat("%.1f MB", static_cast<double>(bytes) / (1 << 20)); }

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

AdmissionBudget::Ticket& AdmissionBudget::Ticket::operator=(Ticket&& other) noexcept {
  if (this != &other) {
    Release();
    budget_ = std::exchange(other.budget_, nullptr);
    bytes_ = std::exchange(other.bytes_, 0);
  }
  return *this;
}

void AdmissionBudget::Ticket::Release() {
  if (budget_ != nullptr) budget_->Return(bytes_);
  budget_ = nullptr;
  bytes_ = 0;
}

AdmissionBudget::AdmissionBudget(int64_t max_bytes, std::string flag, int64_t trim_above_bytes,
                                 std::chrono::milliseconds trim_interval)
    : max_bytes_(max_bytes), flag_(std::move(flag)), trim_above_bytes_(trim_above_bytes), trim_interval_(trim_interval) {}

absl::StatusOr<AdmissionBudget::Ticket> AdmissionBudget::Reserve(int64_t bytes) {
  if (bytes < 0) bytes = 0;
  if (bytes > max_bytes_) {
    return absl::ResourceExhaustedError(absl::StrCat("this request needs ~", Mb(bytes), ", more than the ",
                                                     Mb(max_bytes_), " this server allows in flight at once (",
                                                     flag_, "); retrying will not help"));
  }
  int64_t now = in_flight_.load(std::memory_order_relaxed);
  do {
    if (now + bytes > max_bytes_) {
      return absl::ResourceExhaustedError(absl::StrCat("server busy: ", Mb(now), " in flight of ", Mb(max_bytes_),
                                                       " (", flag_, "); this request needs ~", Mb(bytes),
                                                       "; retry later"));
    }
  } while (!in_flight_.compare_exchange_weak(now, now + bytes, std::memory_order_relaxed));
  return Ticket(this, bytes);
}

void AdmissionBudget::Return(int64_t bytes) {
  const int64_t left = in_flight_.fetch_sub(bytes, std::memory_order_relaxed) - bytes;
#if defined(__GLIBC__)
  if (trim_above_bytes_ <= 0 || bytes < trim_above_bytes_) return;
  // At most once per interval while requests keep coming, and always when
  // the last one of a burst is done (nothing left in flight).
  const int64_t now = NowNs();
  int64_t last = last_trim_ns_.load(std::memory_order_relaxed);
  const int64_t interval = std::chrono::duration_cast<std::chrono::nanoseconds>(trim_interval_).count();
  if (left != 0 && now - last < interval) return;
  if (!last_trim_ns_.compare_exchange_strong(last, now) && left != 0) return;
  malloc_trim(0);
#endif
}

void LimitMallocArenas(int arenas) {
#if defined(__GLIBC__)
  mallopt(M_ARENA_MAX, arenas);
#else
  (void)arenas;
#endif
}

}  // namespace motionsearch::rpc
