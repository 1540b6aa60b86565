//! `Aravq::step` allocates nothing on the heap except when it adds a model vector (and on an
//! error, whose message is built lazily only when formatted).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use engram_aravq::{Aravq, AravqConfig, InputScale, ModelSet, Novelty};

struct Counting;

thread_local! {
    // Per thread: the test harness's other threads allocate whenever they like (a global
    // counter made this test flaky in CI).
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_does_not_allocate_unless_it_adds_a_model_vector() {
    for novelty in [Novelty::Mean, Novelty::Set] {
        let config = AravqConfig {
            novelty,
            scale: InputScale {
                min: vec![0.0; 3],
                max: vec![2.0; 3],
            },
            ..AravqConfig::default()
        };
        let models =
            ModelSet::from_vectors(3, &[vec![0.1, 0.2, 0.3], vec![0.9, 0.8, 0.7]]).unwrap();
        let mut a = Aravq::with_models(config, models).unwrap();
        let frames: Vec<[f32; 3]> = (0..5000)
            .map(|t| {
                let x = ((t / 97) % 5) as f32 * 0.4 + ((t * 31 % 17) as f32) * 0.001;
                [x, 2.0 - x, (x * 3.0) % 2.0]
            })
            .collect();
        let mut steps_checked = 0;
        for (t, f) in frames.iter().enumerate() {
            let before = allocs();
            let s = a.step(f).unwrap();
            let after = allocs();
            if !s.allocated {
                assert_eq!(
                    after, before,
                    "frame {t} allocated without adding a model vector"
                );
                steps_checked += 1;
            }
            if t % 1000 == 999 {
                a.reset_episode();
            }
        }
        assert!(steps_checked > 4000);
        assert!(
            a.model_count() > 2,
            "the signal should add model vectors too"
        );
    }
}
