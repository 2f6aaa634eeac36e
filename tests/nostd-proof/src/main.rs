//! The no_std link proof: a freestanding x86_64 Linux binary with no C runtime that
//! calls into `tessera-shared` and `tessera-controller` for real and exits 0 when every
//! check passes. It cannot link if std, alloc or libc is anywhere in their graph.

#![no_std]
#![no_main]

use tessera_shared::compat::{CompatMatrix, VisibilityMask};
use tessera_shared::focus::tile_angles;
use tessera_shared::{Preset, Scenario, Vec3};

/// Exit codes: which check failed.
const OK: i32 = 0;
const BAD_SCENARIO: i32 = 2;
const ANGLE_OUTSIDE_LIMITS: i32 = 3;
const BAD_FINGERPRINT: i32 = 4;
const BAD_COMPAT: i32 = 5;

fn checks() -> i32 {
    let scenario = Scenario::preset(Preset::Conference2Ue);
    if scenario.validate().is_err() || scenario.tile_count() != 126 {
        return BAD_SCENARIO;
    }
    let ap = scenario.access_point();
    let focal_points =
        [Vec3::new(0.0, 0.0, 1.5), Vec3::new(f32::NAN, 1.0, 1.0), Vec3::new(1e30, -1e30, 0.0)];
    for i in 0..scenario.tile_count() {
        let Some(tile) = scenario.tile(i) else { return BAD_SCENARIO };
        for f in &focal_points {
            let a = tile_angles(&tile.centre, &ap, f, &tile.limits);
            if !tile.limits.contains(a) {
                return ANGLE_OUTSIDE_LIMITS;
            }
        }
    }
    // SHA-256 runs: the fingerprint matches the value the std test suite pins.
    if scenario.fingerprint().0 != 0x7485_f1c5_5388_fdaf {
        return BAD_FINGERPRINT;
    }
    let users = [Vec3::new(2.0, 1.0, 1.5), Vec3::new(-2.0, -3.0, 1.5)];
    let c = CompatMatrix::compute(&scenario, &users, &VisibilityMask::all_visible());
    let b = c.greedy_allocation();
    if c.allocation_score(&b[..scenario.segment_count()]) <= 0.0 {
        return BAD_COMPAT;
    }
    let _ = tessera_controller::shared::limits::MAX_TILES;
    OK
}

extern "C" fn entry() -> ! {
    exit(checks())
}

fn exit(code: i32) -> ! {
    // SAFETY: exit_group(2) never returns and touches no memory of ours.
    unsafe {
        core::arch::asm!("syscall", in("rax") 231, in("rdi") code, options(noreturn, nostack));
    }
}

/// The process entry point: align the stack and call [`entry`].
#[unsafe(naked)]
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    core::arch::naked_asm!("xor rbp, rbp", "and rsp, -16", "call {entry}", "ud2", entry = sym entry);
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    exit(101)
}

/// The precompiled `core` references it even with `panic = "abort"`.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

// The memory functions the compiler emits calls to, as volatile byte loops so they are
// not turned back into calls to themselves.

/// # Safety
/// `dst` and `src` valid for `n` bytes, not overlapping.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    for i in 0..n {
        unsafe { dst.add(i).write_volatile(src.add(i).read_volatile()) };
    }
    dst
}

/// # Safety
/// `dst` and `src` valid for `n` bytes; they may overlap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize) < (src as usize) {
        for i in 0..n {
            unsafe { dst.add(i).write_volatile(src.add(i).read_volatile()) };
        }
    } else {
        for i in (0..n).rev() {
            unsafe { dst.add(i).write_volatile(src.add(i).read_volatile()) };
        }
    }
    dst
}

/// # Safety
/// `dst` valid for `n` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
    for i in 0..n {
        unsafe { dst.add(i).write_volatile(c as u8) };
    }
    dst
}

/// # Safety
/// `a` and `b` valid for `n` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    for i in 0..n {
        let (x, y) = unsafe { (a.add(i).read_volatile(), b.add(i).read_volatile()) };
        if x != y {
            return x as i32 - y as i32;
        }
    }
    0
}

/// # Safety
/// `a` and `b` valid for `n` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    unsafe { memcmp(a, b, n) }
}
