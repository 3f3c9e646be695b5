# Cross-stage tests and tests on the real data (which skip when it is absent).
ms_add_test(data_test cmu_data_test.cc cross_format_test.cc)
