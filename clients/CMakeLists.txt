foreach(client armpc plant supervisor monitor)
  add_subdirectory(${client})
endforeach()
