# kwsim-bench-ct-import: CT import time of a 512 x 512 x 400 DICOM series (issue 13).
add_executable(kwsim-bench-ct-import ct_import_bench.cc)
target_link_libraries(kwsim-bench-ct-import PRIVATE kwsim_volume kwsim_bench_support kwsim_warnings)
