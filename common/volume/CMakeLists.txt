# kwsim_volume: bricked voxel bone volume, procedural hand phantom, marching
# cubes surfaces and CT/MetaImage/NRRD input. Pure: no threads, no DDS.
add_library(kwsim_volume STATIC
  volume.cc
  phantom.cc
  marching_cubes.cc
  volume_io.cc
  volume_export.cc
)
target_link_libraries(kwsim_volume PUBLIC kwsim_math PRIVATE PkgConfig::ZSTD kwsim_warnings)
find_package(ZLIB REQUIRED)  # volume_export.cc: NRRD gzip, MetaImage zlib
target_link_libraries(kwsim_volume PRIVATE ZLIB::ZLIB)
# CT import (issue 13): NIfTI via libnifti2 (Debian's NIFTIConfig.cmake names /usr/lib paths that do not exist: find_library), DICOM via GDCM.
find_library(KWSIM_NIFTI2_LIB nifti2 REQUIRED)
find_library(KWSIM_ZNZ_LIB znz REQUIRED)
find_package(GDCM CONFIG REQUIRED)
target_sources(kwsim_volume PRIVATE ct_build.cc ct_nifti.cc ct_dicom.cc)
target_include_directories(kwsim_volume SYSTEM PRIVATE /usr/include/nifti)
target_link_libraries(kwsim_volume PRIVATE ${KWSIM_NIFTI2_LIB} ${KWSIM_ZNZ_LIB} gdcmMSFF ZLIB::ZLIB m)
