# Sourced by tests/package/check_deb.sh and tests/netns/multihost.sh: the command lines of the
# armpc systemd units as systemd would run them, so the tests run what the units run.
#
#   unit_env_load FILE [KEY=VALUE...]   load an EnvironmentFile into UNIT_ENV (later pairs override)
#   unit_expand STRING                  ${VAR} and $VAR replaced from UNIT_ENV (unset: nothing)
#   unit_exec UNITFILE [Pre]            the ExecStart (or ExecStartPre) line of a unit, expanded
declare -gA UNIT_ENV=()

unit_env_load() {
  local file=$1 line
  shift
  while IFS= read -r line || [ -n "$line" ]; do
    [[ "$line" =~ ^([A-Za-z_][A-Za-z_0-9]*)=(.*)$ ]] || continue
    local key=${BASH_REMATCH[1]} value=${BASH_REMATCH[2]}
    # systemd takes the quotes off a "double-quoted value", as a shell does.
    [[ "$value" =~ ^\"(.*)\"$ ]] && value=${BASH_REMATCH[1]}
    UNIT_ENV[$key]=$value
  done <"$file"
  for line in "$@"; do UNIT_ENV[${line%%=*}]=${line#*=}; done
}

# systemd puts ${VAR} in as one word and splits $VAR on whitespace; the armpc units' values
# have no spaces where ${VAR} is used, so plain text substitution gives the same argv.
unit_expand() {
  local s=$1 k
  # Longest names first: $ARMPC_X must not eat the prefix of $ARMPC_X_ARGS.
  for k in $(printf '%s\n' "${!UNIT_ENV[@]}" | awk '{ print length, $0 }' | sort -rn | cut -d' ' -f2); do
    s=${s//"\${$k}"/${UNIT_ENV[$k]}}
    s=${s//"\$$k"/${UNIT_ENV[$k]}}
  done
  printf '%s' "$s" | sed -E 's/\$\{[A-Za-z_0-9]+\}|\$[A-Za-z_][A-Za-z_0-9]*//g; s/ +/ /g; s/ $//'
}

unit_exec() {
  local line
  line=$(sed -n "s/^ExecStart${2:-}=//p" "$1")
  [ -n "$line" ] || { echo "unit_exec: no ExecStart${2:-} in $1" >&2; return 1; }
  unit_expand "$line"
}
