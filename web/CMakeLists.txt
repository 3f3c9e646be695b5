# The web viewer (docs/web.md): the server, and the page it serves.
add_subdirectory(server)
