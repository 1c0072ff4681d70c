# kwsim_physics: the pure drilling physics core (FSM, virtual fixtures, feed
# model). No threads, no DDS, no I/O. Add further sources to this one list.
add_library(kwsim_physics STATIC
  fsm.cc
  fixtures.cc
  feed_model.cc
  passivity.cc
)
target_link_libraries(kwsim_physics PUBLIC kwsim_math PRIVATE kwsim_warnings)
