foreach(client armpc plant supervisor monitor python)
  add_subdirectory(${client})
endforeach()
