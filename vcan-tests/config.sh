# shellcheck shell=bash
# Settings of the vcan suite, sourced by run, scenarios.sh and lib.sh.
#
# Every value is a default: a variable already set in the environment wins, so a
# slow machine or a debugging session changes a timeout without editing a script
# (e.g. `VCAN_FRAME_TIMEOUT_S=120 vcan-tests/run`). run records the values in
# force in <results>/run.env, and the scenarios inside the VM read them from there.
#
# The timeouts are sized for the emulated VM (software emulation, no KVM), where
# a 10 ms gap was measured to stretch to 200 ms now and then. A timeout is only
# the limit after which a scenario gives up: a passing run never waits for it.

# The SocketCAN interface the scenarios use.
: "${VCAN_IFACE:=vcan0}"

# Waiting for a process to open its CAN socket (candump, the plant, the daemon).
: "${VCAN_READY_TIMEOUT_S:=30}"
# Waiting for an expected frame to show up in a candump log.
: "${VCAN_FRAME_TIMEOUT_S:=60}"
# Waiting for a background process to exit by itself (e.g. a lock-step plant run).
: "${VCAN_EXIT_TIMEOUT_S:=300}"
# Hard limit for one scenario, after which it is killed and counted as failed.
: "${VCAN_SCENARIO_TIMEOUT_S:=600}"
# Interval of the polling loops above.
: "${VCAN_POLL_S:=0.05}"

# The VM: hard limit for the whole boot plus all scenarios, memory and cores.
: "${VCAN_VM_TIMEOUT_S:=1500}"
: "${VCAN_VM_MEMORY:=1G}"
: "${VCAN_VM_CPUS:=2}"

# Kernel modules the guest must not load. udev would load them for the emulated
# hardware (KVM, AHCI/SCSI, input, watchdog/SMBus, crypto accelerators); no test
# needs them, and under emulation loading them took 16 of 27 s of the boot (kvm
# alone 9 s). Passed as modprobe.blacklist= on the kernel command line.
: "${VCAN_VM_MODULE_BLACKLIST:=kvm_amd,kvm_intel,kvm,irqbypass,ccp,ahci,libahci,libata,sr_mod,cdrom,sg,scsi_mod,scsi_common,psmouse,serio_raw,evdev,pcspkr,button,iTCO_wdt,iTCO_vendor_support,intel_pmc_bxt,lpc_ich,i2c_i801,i2c_smbus,aesni_intel,crypto_simd,cryptd,ghash_clmulni_intel,sha1_ssse3,sha256_ssse3,sha512_ssse3,sha512_generic,crc32_pclmul,crc32c_intel,crct10dif_pclmul,crct10dif_common}"

# Cargo profile of the binaries under test (debug or release).
: "${VCAN_PROFILE:=debug}"
# 1: scenarios.sh copies the binaries under test to a local directory first (in the VM a
# start from the 9p share took 4-5 s); 0: they run where cargo put them.
: "${VCAN_COPY_BINARIES:=1}"

# Pinned versions of the Python tools, installed into a private venv by run.
: "${VCAN_VIRTME_NG_VERSION:=1.42}"
: "${VCAN_CANTOOLS_VERSION:=45.1.0}"
# The independent J1939 stack of the service-tool scenario (13) and its CAN layer.
: "${VCAN_PYTHON_CAN_VERSION:=4.6.1}"
: "${VCAN_CAN_J1939_VERSION:=2.0.12}"

export VCAN_IFACE VCAN_READY_TIMEOUT_S VCAN_FRAME_TIMEOUT_S VCAN_EXIT_TIMEOUT_S \
    VCAN_SCENARIO_TIMEOUT_S VCAN_POLL_S VCAN_VM_TIMEOUT_S VCAN_VM_MEMORY VCAN_VM_CPUS VCAN_VM_MODULE_BLACKLIST \
    VCAN_PROFILE VCAN_COPY_BINARIES VCAN_VIRTME_NG_VERSION VCAN_CANTOOLS_VERSION \
    VCAN_PYTHON_CAN_VERSION VCAN_CAN_J1939_VERSION

# --- daemon and plant scenarios ------------------------------------------------
# Lock-step: the plant's longest wait (wall clock) for the daemon's valve command per
# cycle. Only reached when the daemon is silent; a nominal run never waits that long, and
# a timeout in a run that compares frames is a failure (the plant counts them).
: "${VCAN_COMMAND_TIMEOUT_MS:=5000}"
# The same for scenarios where the daemon is gone on purpose (killed, link down): every
# remaining cycle waits this long, so it is short. A cycle in the VM takes well under it.
: "${VCAN_DEAD_COMMAND_TIMEOUT_MS:=100}"
# Receive buffer of the candump logging a stroke, bytes (candump -r; as root beyond
# net.core.rmem_max). With the default buffer candump, descheduled in the emulated VM,
# lost a third of the frames of a stroke.
: "${VCAN_CANDUMP_RCVBUF_BYTES:=33554432}"
# Seed of the plant's sensor noise, the same for the vcan run and `sheetpilerd simulate`.
: "${VCAN_SEED:=7}"
# How long the link stays down in the link scenario, s (wall clock; the plant's and the
# daemon's reaction is counted in cycles, not in seconds).
: "${VCAN_LINK_DOWN_S:=2}"
# How long the J1939 scenario watches the bus after the daemon's Cannot Claim, s (wall
# clock; its judgement wants at least 1 s of log after it with no frame from the daemon).
: "${VCAN_J1939_SILENCE_S:=1.5}"
# Simulated time of each of the latency scenario's two runs (daemon, bare echo), s: 14 in
# the suite, 20 for the benchmark (README, "Latency over vcan").
: "${VCAN_LATENCY_DURATION_S:=14}"

export VCAN_COMMAND_TIMEOUT_MS VCAN_DEAD_COMMAND_TIMEOUT_MS VCAN_CANDUMP_RCVBUF_BYTES VCAN_SEED VCAN_LINK_DOWN_S \
    VCAN_J1939_SILENCE_S VCAN_LATENCY_DURATION_S
