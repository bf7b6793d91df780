# Finds the individual ViSP 3.5 component libraries installed from Debian's split
# packages (libvisp-<component>-dev) without the libvisp-dev metapackage, which is
# the only one shipping VISPConfig.cmake and would pull in every component.
# Defines imported targets visp::<component> for each requested component.
find_path(VISPModules_INCLUDE_DIR visp3/core/vpConfig.h
  PATHS /usr/include/${CMAKE_LIBRARY_ARCHITECTURE} /usr/local/include)
set(_visp_missing "")
foreach(c ${VISPModules_FIND_COMPONENTS})
  find_library(VISPModules_${c}_LIBRARY NAMES visp_${c})
  if(VISPModules_${c}_LIBRARY AND NOT TARGET visp::${c})
    add_library(visp::${c} UNKNOWN IMPORTED)
    set_target_properties(visp::${c} PROPERTIES
      IMPORTED_LOCATION ${VISPModules_${c}_LIBRARY}
      INTERFACE_INCLUDE_DIRECTORIES ${VISPModules_INCLUDE_DIR})
    set(VISPModules_${c}_FOUND TRUE)
  elseif(NOT VISPModules_${c}_LIBRARY)
    list(APPEND _visp_missing ${c})
  endif()
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(VISPModules
  REQUIRED_VARS VISPModules_INCLUDE_DIR HANDLE_COMPONENTS
  REASON_FAILURE_MESSAGE "missing ViSP components: ${_visp_missing} (run scripts/setup.sh)")
