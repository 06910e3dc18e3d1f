# meshes/: small meshes the project makes itself, written at build time by `prt mesh generate`
# into <build>/meshes/, plus fetch_bunny.sh for the Stanford bunny from the npm registry.
set(PRT_GENERATED_MESHES sphere box plane_occluder torus)
set(outputs "")
foreach(kind IN LISTS PRT_GENERATED_MESHES)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${kind}.obj)
  add_custom_command(OUTPUT ${out}
    COMMAND prt mesh generate ${kind} -o ${out}
    DEPENDS prt
    COMMENT "Generating meshes/${kind}.obj" VERBATIM)
  list(APPEND outputs ${out})
endforeach()
add_custom_target(generated_meshes ALL DEPENDS ${outputs})
