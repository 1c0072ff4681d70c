# Programs that check kwsim against other DDS stacks (issue 12).
add_subdirectory(fastdds)
