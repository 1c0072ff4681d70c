add_subdirectory(fastdds)
