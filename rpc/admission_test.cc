#include "rpc/admission.h"

#include <thread>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch::rpc {
namespace {

using ::testing::HasSubstr;

constexpr int64_t kMb = 1 << 20;

TEST(AdmissionBudgetTest, ReservesUntilTheBudgetIsSpentAndReleasesOnDestruction) {
  AdmissionBudget budget(100 * kMb);
  absl::StatusOr<AdmissionBudget::Ticket> a = budget.Reserve(60 * kMb);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(budget.in_flight_bytes(), 60 * kMb);
  absl::StatusOr<AdmissionBudget::Ticket> b = budget.Reserve(50 * kMb);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(b.status().message(), HasSubstr("server busy: 60.0 MB in flight of 100.0 MB (--max-inflight-mb)"));
  EXPECT_THAT(b.status().message(), HasSubstr("retry later"));
  {
    absl::StatusOr<AdmissionBudget::Ticket> c = budget.Reserve(40 * kMb);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(budget.in_flight_bytes(), 100 * kMb);
  }
  EXPECT_EQ(budget.in_flight_bytes(), 60 * kMb);
  AdmissionBudget::Ticket moved = *std::move(a);
  EXPECT_EQ(budget.in_flight_bytes(), 60 * kMb);
  moved.Release();
  EXPECT_EQ(budget.in_flight_bytes(), 0);
}

TEST(AdmissionBudgetTest, ARequestLargerThanTheWholeBudgetIsToldRetryingWillNotHelp) {
  AdmissionBudget budget(10 * kMb, "--max-inflight-mb");
  absl::StatusOr<AdmissionBudget::Ticket> t = budget.Reserve(11 * kMb);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(t.status().message(), HasSubstr("retrying will not help"));
}

TEST(AdmissionBudgetTest, ConcurrentReservationsNeverExceedTheBudget) {
  AdmissionBudget budget(10 * kMb);
  std::atomic<int64_t> peak{0};
  std::atomic<int> refused{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 2000; ++i) {
        absl::StatusOr<AdmissionBudget::Ticket> ticket = budget.Reserve(3 * kMb);
        if (!ticket.ok()) {
          ++refused;
          continue;
        }
        int64_t now = budget.in_flight_bytes(), seen = peak.load();
        while (now > seen && !peak.compare_exchange_weak(seen, now)) {
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_LE(peak.load(), 10 * kMb);
  EXPECT_EQ(budget.in_flight_bytes(), 0);
}

}  // namespace
}  // namespace motionsearch::rpc
