//! `iaac._core.Emulator`: the ecat-sim EtherCAT emulator (the arm by default) served on a raw
//! interface or UDP from a native thread that never takes the GIL — so a MainDevice in the same
//! Python process that holds the GIL while it waits for frames (pysoem's `config_init`) is
//! still answered.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use ecat_sim::config::Config;
use ecat_sim::link::LinkStats;
use ecat_sim::{Endpoint, ServeOptions, Server, StartError, refused_option, serving_rt};
use iaac_daemon::emulated::{WorldReader, world_slot};
use iaac_proto::rt::RtOptions;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::stamped_wrench_to_py;
use crate::errors::{realtime_refused, value_error};

/// How often a blocked `wait` re-takes the GIL to let Python handle signals.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// An emulated EtherCAT line served on one endpoint.
#[pyclass(name = "Emulator", module = "iaac._core", frozen)]
pub struct PyEmulator {
    config: Config,
    endpoint: Endpoint,
    pcap: Option<String>,
    /// The serving thread's real-time setup (`fifo_priority`, `cpu`), checked at construction.
    rt: Option<RtOptions>,
    server: Mutex<Option<Server>>,
    /// Counters of the last stopped run (a stopped server is dropped).
    last: Mutex<LinkStats>,
    /// The world's contact wrench, published by the serving thread (of the last run).
    world: Mutex<Option<WorldReader>>,
}

fn stats_dict<'py>(py: Python<'py>, s: LinkStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("frames_in", s.received)?;
    d.set_item("frames_out", s.replied)?;
    d.set_item("malformed", s.malformed)?;
    d.set_item("lost", s.lost)?;
    d.set_item("oversized", s.oversized)?;
    d.set_item("send_failed", s.send_failed)?;
    Ok(d)
}

fn config_error(e: ecat_sim::config::ConfigError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl PyEmulator {
    fn lock(&self) -> std::sync::MutexGuard<'_, Option<Server>> {
        // A panic while holding the lock cannot leave the Option inconsistent.
        self.server.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn running(&self) -> bool {
        self.lock().as_ref().is_some_and(Server::is_running)
    }
}

#[pymethods]
impl PyEmulator {
    /// Validate the configuration (`config`: a TOML file path, or `config_text`: TOML text;
    /// neither: the arm) and the real-time options (`fifo_priority` 1–99: the serving thread at
    /// SCHED_FIFO with memory locked; `cpu`: pinned to it), and remember the endpoint (exactly
    /// one of `iface`, `udp`).
    #[new]
    #[pyo3(signature = (
        *, iface = None, udp = None, config = None, config_text = None, pcap = None,
        fifo_priority = None, cpu = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        iface: Option<String>,
        udp: Option<String>,
        config: Option<String>,
        config_text: Option<String>,
        pcap: Option<String>,
        fifo_priority: Option<i32>,
        cpu: Option<usize>,
    ) -> PyResult<Self> {
        let rt = serving_rt(fifo_priority, cpu);
        if let Some(rt) = &rt {
            rt.check()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
        }
        let endpoint = match (iface, udp) {
            (Some(i), None) => Endpoint::Iface(i),
            (None, Some(u)) => Endpoint::Udp(u),
            _ => {
                return Err(value_error(
                    "iface/udp",
                    "exactly one of `iface` and `udp` is required",
                ));
            }
        };
        let config = match (config, config_text) {
            (Some(_), Some(_)) => {
                return Err(value_error(
                    "config/config_text",
                    "give a file or a text, not both",
                ));
            }
            (Some(path), None) => Config::from_file(&path).map_err(config_error)?,
            (None, Some(text)) => Config::from_toml(&text).map_err(config_error)?,
            (None, None) => Config::default(),
        };
        Ok(Self {
            config,
            endpoint,
            pcap,
            rt,
            server: Mutex::new(None),
            last: Mutex::new(LinkStats::default()),
            world: Mutex::new(None),
        })
    }

    /// Bind the endpoint and start serving on a native thread. Raises ValueError for a
    /// configuration the server refuses (naming the key), RealtimeRefused when the kernel
    /// refuses a real-time option (before the socket is opened), OSError when the socket or the
    /// pcap file cannot be opened, RuntimeError when already running.
    fn start(&self, py: Python<'_>) -> PyResult<()> {
        let mut guard = self.lock();
        if guard.as_ref().is_some_and(Server::is_running) {
            return Err(PyRuntimeError::new_err("the emulator is already running"));
        }
        let (observer, world) = world_slot();
        let options = ServeOptions {
            pcap: self.pcap.clone().map(Into::into),
            observer: Some(observer),
            rt: self.rt.clone(),
        };
        let server = Server::start_with(self.config.clone(), &self.endpoint, options).map_err(
            |e| match e {
                StartError::Config(c) => config_error(c),
                StartError::Rt(r) => realtime_refused(py, refused_option(&r), r),
                other => PyOSError::new_err(other.to_string()),
            },
        )?;
        *guard = Some(server);
        *self.world.lock().unwrap_or_else(|p| p.into_inner()) = Some(world);
        Ok(())
    }

    /// The emulated world's newest contact wrench (F/T sensor frame, N and N·m, noise-free)
    /// as `(stamp, wrench)`, stamp in seconds on CLOCK_MONOTONIC, written by the serving thread
    /// each time a frame moved the world; None before the first frame of the first run (the
    /// last one after `stop`).
    fn world_wrench<'py>(
        &self,
        py: Python<'py>,
    ) -> Option<(f64, Bound<'py, numpy::PyArray1<f64>>)> {
        let mut world = self.world.lock().unwrap_or_else(|p| p.into_inner());
        let s = world.as_mut()?.latest();
        (s.seq > 0).then(|| stamped_wrench_to_py(py, &s))
    }

    /// Stop serving (within 100 ms), flush the pcap, and return the final counters. Raises
    /// OSError if serving had ended on an I/O error (of the socket or the pcap). Idempotent.
    fn stop<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let taken = self.lock().take();
        if let Some(mut server) = taken {
            // Joining the thread may take up to the socket time-out: without the GIL.
            let result = py.detach(move || server.stop());
            let stats = result.map_err(|e| PyOSError::new_err(e.to_string()))?;
            *self.last.lock().unwrap_or_else(|p| p.into_inner()) = stats;
        }
        self.stats(py)
    }

    /// Counters so far: frames_in (requests received), frames_out (replies sent), malformed
    /// (refused, no reply), lost (to injected faults), oversized (longer than an EtherCAT frame,
    /// dropped), send_failed (replies the socket refused to send, dropped).
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let live = self.lock().as_ref().map(Server::stats);
        let s = live.unwrap_or_else(|| *self.last.lock().unwrap_or_else(|p| p.into_inner()));
        stats_dict(py, s)
    }

    /// Block until the serving thread ends or `timeout` seconds pass (None: forever), with the
    /// GIL released; every 50 ms the GIL is taken back to run Python's signal handlers (so
    /// SIGINT raises KeyboardInterrupt here). Returns whether serving has ended.
    #[pyo3(signature = (timeout = None))]
    fn wait(&self, py: Python<'_>, timeout: Option<f64>) -> PyResult<bool> {
        let deadline = match timeout {
            Some(t) if !(t.is_finite() && t >= 0.0) => {
                return Err(value_error(
                    "timeout",
                    format!("{t}: expected a finite time >= 0 s"),
                ));
            }
            Some(t) => Some(Instant::now() + Duration::from_secs_f64(t)),
            None => None,
        };
        loop {
            if !self.running() {
                return Ok(true);
            }
            let now = Instant::now();
            let nap = match deadline {
                Some(d) if now >= d => return Ok(false),
                Some(d) => SIGNAL_POLL.min(d - now),
                None => SIGNAL_POLL,
            };
            py.detach(|| std::thread::sleep(nap));
            py.check_signals()?;
        }
    }

    /// Whether the line is being served.
    #[getter(running)]
    fn is_running(&self) -> bool {
        self.running()
    }

    /// The bound UDP address as "host:port" while serving on UDP (None otherwise).
    #[getter]
    fn udp_address(&self) -> Option<String> {
        self.lock()
            .as_ref()
            .and_then(Server::udp_addr)
            .map(|a| a.to_string())
    }

    /// Number of SubDevices on the configured line.
    #[getter]
    fn devices(&self) -> usize {
        self.config.device_count()
    }
}

/// Registers the class and the range of its `fifo_priority` (iaac-proto's, the engine's too).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEmulator>()?;
    m.add("MIN_FIFO_PRIORITY", iaac_proto::rt::MIN_FIFO_PRIORITY)?;
    m.add("MAX_FIFO_PRIORITY", iaac_proto::rt::MAX_FIFO_PRIORITY)
}
