# The vloc library, one target per domain; each uses only the ones listed before it.
add_subdirectory(util)
add_subdirectory(camera)
add_subdirectory(geometry)
add_subdirectory(geo)
add_subdirectory(image)
add_subdirectory(io)
add_subdirectory(render)
