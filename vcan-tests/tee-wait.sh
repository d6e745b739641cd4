# shellcheck shell=bash
# tee_wait LOGFILE CMD...: run CMD with stdout and stderr copied to LOGFILE and to our
# stdout, wait for it and return its exit status.
#
# CMD runs in the background and we wait with the `wait` builtin, which a signal
# interrupts: the caller's traps run at once instead of after CMD has ended, and
# TEE_WAIT_PID (CMD's pid while it runs) tells them what to stop. Call
# tee_wait_cleanup from the caller's EXIT trap.

TEE_WAIT_PID=""
TEE_WAIT_DIR=""

tee_wait() {
    local logf="$1" tee_pid rc=0
    shift
    TEE_WAIT_DIR="$(mktemp -d)"
    mkfifo "$TEE_WAIT_DIR/out"
    tee "$logf" <"$TEE_WAIT_DIR/out" &
    tee_pid=$!
    "$@" </dev/null >"$TEE_WAIT_DIR/out" 2>&1 &
    TEE_WAIT_PID=$!
    wait "$TEE_WAIT_PID" || rc=$?
    TEE_WAIT_PID=""
    wait "$tee_pid" || true
    rm -rf "$TEE_WAIT_DIR"
    TEE_WAIT_DIR=""
    return "$rc"
}

# tee_wait_cleanup: stop a CMD still running (SIGTERM; `timeout` passes it on to its
# whole process group) and remove the FIFO.
tee_wait_cleanup() {
    if [[ -n "$TEE_WAIT_PID" ]] && kill -0 "$TEE_WAIT_PID" 2>/dev/null; then
        kill -TERM "$TEE_WAIT_PID" 2>/dev/null || true
        wait "$TEE_WAIT_PID" 2>/dev/null || true
    fi
    if [[ -n "$TEE_WAIT_DIR" ]]; then
        rm -rf "$TEE_WAIT_DIR"
    fi
}
