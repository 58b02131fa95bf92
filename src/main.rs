//! The `handme` command. All logic lives in the library; this binary parses flags, calls it,
//! prints human text or one JSON object, and maps failures to exit codes (0 ok, 1 user error,
//! 2 internal failure).

mod cli;

// jemalloc serves every allocation of the process, the graphics driver's included (its
// unprefixed `malloc` replaces glibc's). On a CPU adapter Mesa's lavapipe allocates and frees
// megabytes of scene bins and staging memory each frame; glibc hands those back to the kernel
// and the next frame faults them in again. jemalloc keeps freed pages for reuse: 26-52% more
// 1-sample frames per second on llvmpipe (docs/perf.md).
#[global_allocator]
static GLOBAL: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}
