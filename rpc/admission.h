// Admission by memory: a server's budget of bytes that its requests in
// flight may use at once. A request reserves what it is estimated to cost
// before doing the work, and gets RESOURCE_EXHAUSTED when the budget is
// spent, so a flood of expensive requests is refused instead of driving the
// process out of memory (docs/limits.md). Like Elasticsearch's request
// circuit breaker: it bounds what is admitted, not what is allocated.
//
// Thread-safe.
#ifndef MOTIONSEARCH_RPC_ADMISSION_H_
#define MOTIONSEARCH_RPC_ADMISSION_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

#include "absl/status/statusor.h"

namespace motionsearch::rpc {

class AdmissionBudget {
 public:
  // A reservation, released when destroyed. Move-only.
  class Ticket {
   public:
    Ticket() = default;
    Ticket(Ticket&& other) noexcept { *this = std::move(other); }
    Ticket& operator=(Ticket&& other) noexcept;
    Ticket(const Ticket&) = delete;
    Ticket& operator=(const Ticket&) = delete;
    ~Ticket() { Release(); }
    int64_t bytes() const { return bytes_; }
    void Release();

   private:
    friend class AdmissionBudget;
    Ticket(AdmissionBudget* budget, int64_t bytes) : budget_(budget), bytes_(bytes) {}
    AdmissionBudget* budget_ = nullptr;
    int64_t bytes_ = 0;
  };

  // `max_bytes` > 0; `flag` names the setting in refusals ("--max-inflight-mb").
  // After a ticket of at least `trim_above_bytes` is released, memory the
  // allocator holds free is given back to the system (glibc malloc_trim), at
  // most once per `trim_interval`: a burst of large requests then leaves the
  // process small again; and always when such a ticket
  // is the last in flight. 0 never trims.
  explicit AdmissionBudget(int64_t max_bytes, std::string flag = "--max-inflight-mb",
                           int64_t trim_above_bytes = int64_t{64} << 20,
                           std::chrono::milliseconds trim_interval = std::chrono::seconds(1));
  AdmissionBudget(const AdmissionBudget&) = delete;
  AdmissionBudget& operator=(const AdmissionBudget&) = delete;

  // Reserves `bytes` (at least 0), or RESOURCE_EXHAUSTED: "server busy: N MB
  // in flight of M (--max-inflight-mb); this request needs K MB; retry
  // later", or, for a request larger than the whole budget, one that says
  // retrying will not help.
  absl::StatusOr<Ticket> Reserve(int64_t bytes);

  // What the tickets alive now hold: for a metrics gauge.
  int64_t in_flight_bytes() const { return in_flight_.load(std::memory_order_relaxed); }
  int64_t max_bytes() const { return max_bytes_; }

 private:
  void Return(int64_t bytes);

  const int64_t max_bytes_;
  const std::string flag_;
  const int64_t trim_above_bytes_;
  const std::chrono::milliseconds trim_interval_;
  std::atomic<int64_t> in_flight_{0};
  std::atomic<int64_t> last_trim_ns_{0};
};

// Caps glibc's malloc arenas (M_ARENA_MAX) at `arenas`: by default glibc
// makes up to 8 per core, and memory freed in one arena cannot serve another,
// so a server's RSS after a burst stays near the burst's peak. Call first in
// main. A no-op elsewhere than glibc.
void LimitMallocArenas(int arenas = 2);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_ADMISSION_H_
