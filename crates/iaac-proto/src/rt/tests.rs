//! Tests of the real-time setup: the checks made without the kernel, and each call applied or
//! refused with its errno.

use super::*;

// Each test changes only a thread it spawned, so the test harness's threads are untouched.

#[test]
fn the_options_are_checked_without_asking_the_kernel() {
    assert!(RtOptions::default().check().is_ok());
    let ok = RtOptions {
        fifo_priority: Some(80),
        cpus: Some(vec![0, 1023]),
        lock_memory: Some(4096),
        timer_slack_ns: Some(1),
    };
    assert!(ok.check().is_ok());
    for bad in [
        RtOptions {
            fifo_priority: Some(0),
            ..ok.clone()
        },
        RtOptions {
            fifo_priority: Some(100),
            ..ok.clone()
        },
        RtOptions {
            cpus: Some(vec![]),
            ..ok.clone()
        },
        RtOptions {
            cpus: Some(vec![1024]),
            ..ok.clone()
        },
        RtOptions {
            timer_slack_ns: Some(0),
            ..ok.clone()
        },
    ] {
        assert!(bad.check().is_err(), "{bad:?}");
    }
}

#[test]
fn affinity_to_cpu_0_reads_back() {
    std::thread::spawn(|| {
        set_affinity(&[0]).unwrap();
        assert_eq!(affinity().unwrap(), vec![0]);
    })
    .join()
    .unwrap();
}

#[test]
fn bad_cpu_lists_are_refused_by_name() {
    std::thread::spawn(|| {
        let before = affinity().unwrap();
        assert!(matches!(
            set_affinity(&[]),
            Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "cpus",
                ..
            }))
        ));
        let e = set_affinity(&[5000]).unwrap_err();
        assert!(matches!(
            e,
            Error::Core(iaac_core::Error::OutOfRange {
                parameter: "cpus",
                value: 5000.0,
                ..
            })
        ));
        // A CPU that exists in the mask type but not on this machine: the kernel says EINVAL.
        let e = set_affinity(&[1023]).unwrap_err();
        assert_eq!(
            e,
            Error::Os {
                call: "sched_setaffinity",
                errno: libc::EINVAL
            }
        );
        assert_eq!(
            affinity().unwrap(),
            before,
            "a refused call changes nothing"
        );
    })
    .join()
    .unwrap();
}

#[test]
fn priorities_0_and_100_are_refused_before_any_system_call() {
    for bad in [0, 100, -1] {
        let e = set_fifo_priority(bad).unwrap_err();
        assert!(
            matches!(
                e,
                Error::Core(iaac_core::Error::OutOfRange {
                    parameter: "fifo_priority",
                    ..
                })
            ),
            "{bad}: {e}"
        );
        assert!(e.to_string().contains("allowed: 1 to 99"));
    }
    // `apply` validates before touching anything, so no memory gets locked here.
    let opts = RtOptions {
        fifo_priority: Some(0),
        lock_memory: Some(0),
        ..RtOptions::default()
    };
    assert!(matches!(
        apply(&opts),
        Err(Error::Core(iaac_core::Error::OutOfRange { .. }))
    ));
}

#[test]
fn a_thread_started_once_placed_has_the_cpus_but_not_the_priority() {
    std::thread::spawn(|| {
        let opts = RtOptions {
            fifo_priority: Some(10),
            cpus: Some(vec![0]),
            ..RtOptions::default()
        };
        let mut seen = None;
        let r = apply_then(&opts, || {
            seen = Some(
                std::thread::spawn(|| (affinity().unwrap(), current_policy().unwrap()))
                    .join()
                    .unwrap(),
            );
        });
        assert_eq!(seen, Some((vec![0], Policy::Other)));
        match r {
            Ok(()) => assert_eq!(current_policy().unwrap(), Policy::Fifo(10)),
            // Without CAP_SYS_NICE the priority is refused, after `placed` ran.
            Err(e) => assert!(matches!(e, Error::NotPermitted { .. }), "{e}"),
        }
        // Refused before anything is applied: `placed` is not run.
        let bad = RtOptions {
            fifo_priority: Some(0),
            ..opts
        };
        let mut ran = false;
        assert!(apply_then(&bad, || ran = true).is_err());
        assert!(!ran);
    })
    .join()
    .unwrap();
}

#[test]
fn fifo_priority_is_applied_or_refused_with_errno() {
    std::thread::spawn(|| {
        match set_fifo_priority(10) {
            Ok(()) => {
                assert_eq!(current_policy().unwrap(), Policy::Fifo(10));
                set_normal_scheduling().unwrap();
                assert_eq!(current_policy().unwrap(), Policy::Other);
            }
            // Without CAP_SYS_NICE: a named refusal carrying EPERM, never a panic.
            Err(Error::NotPermitted { call, errno, .. }) => {
                assert_eq!((call, errno), ("pthread_setschedparam", libc::EPERM));
                assert_eq!(current_policy().unwrap(), Policy::Other);
            }
            Err(e) => panic!("unexpected error {e}"),
        }
    })
    .join()
    .unwrap();
}

#[test]
fn timer_slack_is_set_and_read_back() {
    std::thread::spawn(|| {
        set_timer_slack_ns(1).unwrap();
        assert_eq!(timer_slack_ns().unwrap(), 1);
        set_timer_slack_ns(50_000).unwrap();
        assert_eq!(timer_slack_ns().unwrap(), 50_000);
        let e = set_timer_slack_ns(0).unwrap_err();
        assert!(matches!(
            e,
            Error::Core(iaac_core::Error::OutOfRange {
                parameter: "timer_slack_ns",
                ..
            })
        ));
    })
    .join()
    .unwrap();
}

#[test]
fn eperm_maps_to_not_permitted_and_others_to_os() {
    assert!(matches!(
        os_error("x", libc::EPERM, "h"),
        Error::NotPermitted {
            call: "x",
            errno: 1,
            hint: "h"
        }
    ));
    assert_eq!(
        os_error("x", libc::EINVAL, "h"),
        Error::Os {
            call: "x",
            errno: libc::EINVAL
        }
    );
}

#[test]
fn memory_lock_succeeds_or_names_the_refusal() {
    match lock_memory(64 * 1024) {
        Ok(()) => unlock_memory().unwrap(),
        Err(Error::NotPermitted {
            call: "mlockall", ..
        }) => {}
        Err(e) => panic!("unexpected error {e}"),
    }
}
