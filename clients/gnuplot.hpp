// Runs gnuplot without a shell, for every client that plots: arguments are passed as they are,
// so no path or name is ever parsed as a command.
#pragma once

#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <string>
#include <vector>

extern char** environ;

namespace armpc::clients {

// Runs gnuplot with argv as given (posix_spawnp: no shell) and waits; true when it exited 0.
// A non-empty working_dir is where gnuplot runs, so scripts name their files relative to it
// and no path is ever written into a script's text.
inline bool run_gnuplot(const std::vector<std::string>& args, const std::string& working_dir = {}) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  if (posix_spawn_file_actions_init(&actions) != 0) return false;
  if (!working_dir.empty() && posix_spawn_file_actions_addchdir_np(&actions, working_dir.c_str()) != 0) {
    posix_spawn_file_actions_destroy(&actions);
    return false;
  }
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return false;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return false;
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

}  // namespace armpc::clients
