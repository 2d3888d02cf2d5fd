# Man pages, written in scdoc and rendered to troff at build time;
# cli.man_pages checks them against the programs' --help.
include(GNUInstallDirs)
find_program(SCDOC scdoc REQUIRED)
set(pages keystoned.8 keystonectl.1 keystone-tool.1 keystoned.conf.5)
set(outputs "")
foreach(page ${pages})
  string(REGEX MATCH "[0-9]$" section ${page})
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${page})
  add_custom_command(OUTPUT ${out}
    COMMAND ${SCDOC} < ${CMAKE_CURRENT_SOURCE_DIR}/${page}.scd > ${out}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${page}.scd
    COMMENT "scdoc ${page}")
  list(APPEND outputs ${out})
  install(FILES ${out} DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
endforeach()
add_custom_target(man ALL DEPENDS ${outputs})
