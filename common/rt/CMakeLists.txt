# kwsim_rt: the real-time primitives (SPSC queue, seqlock, futex wake,
# histogram; header-only) and the unprivileged priority helpers.
add_library(kwsim_rt STATIC thread_priority.cc)
target_include_directories(kwsim_rt PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_rt PUBLIC Threads::Threads PRIVATE kwsim_warnings)
