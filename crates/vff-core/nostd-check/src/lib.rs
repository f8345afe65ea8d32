//! Compile-time proof that `vff-core` is `no_std` + `alloc`; see `Cargo.toml`.
#![no_std]

extern crate alloc;

use core::alloc::{GlobalAlloc, Layout};
use core::panic::PanicInfo;

/// A bump allocator over a static arena: enough to link `alloc` without std.
struct Arena;

const ARENA_SIZE: usize = 1 << 20;
static mut ARENA: [u8; ARENA_SIZE] = [0; ARENA_SIZE];
static NEXT: core::sync::atomic::AtomicUsize = core::sync::atomic::AtomicUsize::new(0);

unsafe impl GlobalAlloc for Arena {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        use core::sync::atomic::Ordering;
        let align = layout.align();
        let mut start = 0;
        let fetched = NEXT.fetch_update(Ordering::SeqCst, Ordering::SeqCst, |next| {
            start = (next + align - 1) & !(align - 1);
            let end = start.checked_add(layout.size())?;
            (end <= ARENA_SIZE).then_some(end)
        });
        match fetched {
            Ok(_) => unsafe { core::ptr::addr_of_mut!(ARENA).cast::<u8>().add(start) },
            Err(_) => core::ptr::null_mut(),
        }
    }

    unsafe fn dealloc(&self, _ptr: *mut u8, _layout: Layout) {}
}

#[global_allocator]
static ALLOCATOR: Arena = Arena;

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// Exercise the core so that its code is really compiled and linked into this library.
#[unsafe(no_mangle)]
pub extern "C" fn vff_nostd_check() -> f64 {
    use vff_core::schedule::{ScanSchedule, ScheduleConfig, SensorLayout};
    let Ok(mut schedule) = ScanSchedule::new(ScheduleConfig::default(), SensorLayout::Rotating)
    else {
        return f64::NAN;
    };
    let plan = schedule.plan(0, 0.3, 0.0);
    let angles: f64 = plan.angles.iter().sum();
    angles + vff_core::math::wrap_angle(7.0)
}
