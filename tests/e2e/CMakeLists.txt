reglab_add_test_suite(e2e_tests test_e2e.cpp)
