//! Footprint of the controller on the worst default case (conference-4ue: K = 4, L = 4,
//! 126 tiles, so every allocation tick scores all 4^4 = 256 allocations), printed as
//! one JSON line:
//!
//! - `controller_ram_bytes`: `size_of::<Controller>()`, all state and scratch memory
//!   (the image stays in flash);
//! - `step_stack_bytes`: stack high-water mark of one step, the worse of an allocation
//!   tick and a plain tick, measured by stack painting;
//! - `image_bytes_{f32,int8}_{2ue,4ue}`: image sizes for seeded random weights;
//! - `instructions_per_step`: instructions of an allocation tick (the worst step)
//!   counted by callgrind, with `instructions_per_step_mean` over 100 ticks (10
//!   allocations) and `instructions_per_plain_step`; `null` when valgrind is missing;
//! - `ns_per_step_mean`: wall time per step on this machine, native.
//!
//! Run: `cargo run --release -p tessera-controller --example footprint`. The example
//! re-runs itself under `valgrind --tool=callgrind` (see the README for the command).
//!
//! Stack painting reads stack memory below the stack pointer, which needs `unsafe`;
//! it lives here, never in the library.
#![allow(unsafe_code)]

use core::hint::black_box;
use std::process::Command;
use std::time::Instant;

use tessera_controller::{Controller, Fix};
use tessera_shared::image::{ImageOptions, NetworkWeights, Quantization, write_image};
use tessera_shared::{Preset, Scenario, Vec3};

/// Bytes painted below the measuring frame.
const PAINT_BYTES: usize = 256 * 1024;
/// The paint.
const PATTERN: u8 = 0xa5;
/// Stack of the measuring thread (comfortably above the painted region).
const THREAD_STACK_BYTES: usize = 4 * 1024 * 1024;
/// Ticks of the mean-cost run.
const MEAN_TICKS: u32 = 100;

fn image(preset: Preset, quantization: Quantization) -> Vec<u8> {
    let s = Scenario::preset(preset);
    let w = NetworkWeights::random(s.segment_count(), 1);
    write_image(&s, &w, &ImageOptions { quantization, ..ImageOptions::default() })
        .expect("seeded weights fit the scenario")
}

/// Users moving on a small circle, so fixes change every tick.
fn fix(tick: u32) -> Fix {
    let a = tick as f32 * 0.05;
    Fix::from_positions(&[
        Vec3::new(-3.0 + a.cos(), 2.0 + a.sin(), 1.5),
        Vec3::new(3.0 - a.sin(), -4.0 + a.cos(), 1.5),
        Vec3::new(0.5 * a.cos(), 0.0, 1.5),
        Vec3::new(2.0, 4.0 - a.sin(), 1.5),
    ])
}

/// The measured step (callgrind collects exactly this function).
#[inline(never)]
fn footprint_step(c: &mut Controller<'_>, tick: u32) {
    black_box(c.step(tick, &fix(tick)));
}

/// An unmeasured step.
#[inline(never)]
fn plain_step(c: &mut Controller<'_>, tick: u32) {
    black_box(c.step(tick, &fix(tick)));
}

/// Paints `PAINT_BYTES` below the caller's frame; returns the painted range's start.
#[inline(never)]
fn paint() -> usize {
    let mut region = [0u8; PAINT_BYTES];
    for b in region.iter_mut() {
        // SAFETY: a write to a live local.
        unsafe { core::ptr::write_volatile(b, PATTERN) };
    }
    black_box(&mut region).as_ptr() as usize
}

/// Bytes of the painted region a call to `f` overwrote.
#[inline(never)]
fn stack_used(f: &mut dyn FnMut()) -> usize {
    let low = paint();
    f();
    let high = low + PAINT_BYTES;
    let first_dirty = (low..high)
        // SAFETY: the addresses lie in this thread's stack, below the current frame and
        // above the guard page (the thread stack is much larger than the region); the
        // bytes are plain integers, and nothing else uses that memory meanwhile.
        .find(|&addr| unsafe { core::ptr::read_volatile(addr as *const u8) } != PATTERN)
        .unwrap_or(high);
    high - first_dirty
}

fn booted<'a>(scenario: &'a Scenario, image: &'static [u8]) -> Controller<'a> {
    let (c, outcome) = Controller::boot(image, scenario, None);
    assert!(matches!(outcome, tessera_controller::BootOutcome::Policy { .. }), "{outcome:?}");
    c
}

/// Child modes run under callgrind: `alloc` measures one allocation tick, `plain` one
/// plain tick, `mean` the first `MEAN_TICKS` ticks.
fn child(mode: &str, scenario: &Scenario, image: &'static [u8]) {
    let mut c = Box::new(booted(scenario, image));
    match mode {
        "alloc" => {
            (0..10).for_each(|t| plain_step(&mut c, t));
            footprint_step(&mut c, 10);
        }
        "plain" => {
            (0..11).for_each(|t| plain_step(&mut c, t));
            footprint_step(&mut c, 11);
        }
        _ => (0..MEAN_TICKS).for_each(|t| footprint_step(&mut c, t)),
    }
}

/// Instructions callgrind counts inside `footprint_step` for one child mode.
fn callgrind(mode: &str) -> Option<u64> {
    let exe = std::env::current_exe().ok()?;
    let out =
        std::env::temp_dir().join(format!("tessera-footprint-{mode}-{}.out", std::process::id()));
    let status = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg("--toggle-collect=*footprint_step*")
        .arg(&exe)
        .arg("--child")
        .arg(mode)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .ok()?;
    let text = std::fs::read_to_string(&out).ok();
    let _ = std::fs::remove_file(&out);
    if !status.success() {
        return None;
    }
    text?.lines().find_map(|l| {
        l.strip_prefix("summary: ").or(l.strip_prefix("totals: "))?.trim().parse().ok()
    })
}

fn main() {
    let scenario = Scenario::preset(Preset::Conference4Ue);
    let f32_4ue: &'static [u8] =
        Box::leak(image(Preset::Conference4Ue, Quantization::F32).into_boxed_slice());
    let args: Vec<String> = std::env::args().collect();
    if let [_, flag, mode] = args.as_slice()
        && flag == "--child"
    {
        return child(mode, &scenario, f32_4ue);
    }
    let sizes = [
        image(Preset::Conference2Ue, Quantization::F32).len(),
        image(Preset::Conference2Ue, Quantization::Int8).len(),
        f32_4ue.len(),
        image(Preset::Conference4Ue, Quantization::Int8).len(),
    ];
    let stack = std::thread::Builder::new()
        .stack_size(THREAD_STACK_BYTES)
        .spawn(move || {
            let scenario = Scenario::preset(Preset::Conference4Ue);
            let mut c = Box::new(booted(&scenario, f32_4ue));
            let allocation = stack_used(&mut || plain_step(&mut c, 0));
            let plain = stack_used(&mut || plain_step(&mut c, 1));
            allocation.max(plain)
        })
        .expect("spawn the measuring thread")
        .join()
        .expect("measuring thread");
    let mut c = Box::new(booted(&scenario, f32_4ue));
    let start = Instant::now();
    (0..MEAN_TICKS).for_each(|t| plain_step(&mut c, t));
    let ns_per_step = start.elapsed().as_nanos() as f64 / f64::from(MEAN_TICKS);
    let alloc = callgrind("alloc");
    let json = serde_json::json!({
        "controller_ram_bytes": core::mem::size_of::<Controller<'static>>(),
        "step_stack_bytes": stack,
        "image_bytes_f32_2ue": sizes[0],
        "image_bytes_int8_2ue": sizes[1],
        "image_bytes_f32_4ue": sizes[2],
        "image_bytes_int8_4ue": sizes[3],
        "instructions_per_step": alloc,
        "instructions_per_plain_step": callgrind("plain"),
        "instructions_per_step_mean": callgrind("mean").map(|n| n / u64::from(MEAN_TICKS)),
        "ns_per_step_mean": ns_per_step.round(),
    });
    println!("{json}");
}
