# Sourced by scripts/test: each part's wall time and CPU (that of the processes this shell
# waited for), for one line at the end.  `part_done NAME` closes a part; `parts_line`
# prints them and the whole run's.
parts=() part_mark=$SECONDS cpu_mark=0

minutes() { printf '%d:%02d' $(($1 / 60)) $(($1 % 60)); }

children_cpu() {  # sets cpu: the seconds of CPU of the children waited for so far, this
    local stat   # shell's cutime and cstime (fields 16-17 of its stat; $$ is this shell's)
    stat=$(< "/proc/$$/stat")
    read -ra stat <<< "${stat##*) }"  # from field 3 on: the name before may hold spaces
    cpu=$(((stat[13] + stat[14]) / $(getconf CLK_TCK)))
}

part_done() {
    children_cpu
    parts+=("$1 $(minutes $((SECONDS - part_mark))) ($((cpu - cpu_mark)) s CPU)")
    part_mark=$SECONDS cpu_mark=$cpu
}

parts_line() {  # PREFIX: the parts, then the whole run's time and CPU
    local joined
    children_cpu
    joined=$(IFS=,; echo "${parts[*]}")
    echo "$1: ${joined//,/, }; $(minutes "$SECONDS") in all, $cpu s of CPU on $(nproc) cores"
}
