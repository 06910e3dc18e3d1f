# host/: one folder per library, each linking only the layers below it (docs/architecture.md):
#   core <- lighting, cpca, mesh <- io <- rays <- cl <- bake <- dist, pipeline <- cli,
# with render/cpu and render/gl (../render) between pipeline and cli.
add_subdirectory(core)
add_subdirectory(cpca)
add_subdirectory(mesh)
add_subdirectory(io)
add_subdirectory(lighting)
add_subdirectory(rays)
add_subdirectory(cl)
add_subdirectory(bake)
add_subdirectory(dist)
add_subdirectory(pipeline)
add_subdirectory(cli)
