//! The native PPO learner (`quadgym_baselines::ppo`) for `quadgym.train.native`: training runs with the GIL
//! released; the progress callback takes it back once per update.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use quadgym_baselines::PaperExperts;
use quadgym_baselines::ppo::{self, Network, PpoPolicy, PpoSettings};

use crate::env::PyEnvSpec;
use crate::errors::{Kind, args, guard, py_error};

/// The settings' names, in the order of `PpoSettings`.
const SETTING_NAMES: [&str; 11] = [
    "rollout_steps",
    "epochs",
    "minibatches",
    "learning_rate",
    "target_kl",
    "gamma",
    "gae_lambda",
    "clip",
    "hidden",
    "max_grad_norm",
    "initial_log_std",
];

/// The default settings as a dict (`quadgym.train.native.DEFAULTS`).
#[pyfunction]
pub fn native_ppo_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    settings_dict(py, &PpoSettings::default())
}

/// `settings` as a dict of `SETTING_NAMES`.
fn settings_dict<'py>(py: Python<'py>, s: &PpoSettings) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rollout_steps", s.rollout_steps)?;
    d.set_item("epochs", s.epochs)?;
    d.set_item("minibatches", s.minibatches)?;
    d.set_item("learning_rate", s.learning_rate)?;
    d.set_item("target_kl", s.target_kl)?;
    d.set_item("gamma", s.gamma)?;
    d.set_item("gae_lambda", s.gae_lambda)?;
    d.set_item("clip", s.clip)?;
    d.set_item("hidden", PyTuple::new(py, &s.hidden)?)?;
    d.set_item("max_grad_norm", s.max_grad_norm)?;
    d.set_item("initial_log_std", s.initial_log_std)?;
    Ok(d)
}

fn settings_from(py: Python<'_>, given: Option<&Bound<'_, PyDict>>) -> PyResult<PpoSettings> {
    let mut s = PpoSettings::default();
    let Some(given) = given else { return Ok(s) };
    for (key, value) in given.iter() {
        let name: String = key.extract().unwrap_or_default();
        let bad = |expected: &str| {
            let shown = value
                .repr()
                .map_or_else(|_| "<unprintable>".into(), |r| r.to_string());
            py_error(
                py,
                Kind::Config,
                format!("invalid {name}={shown}; expected {expected}"),
            )
        };
        let int = || -> PyResult<usize> {
            if value.is_instance_of::<pyo3::types::PyBool>() {
                return Err(bad("a non-negative integer"));
            }
            value
                .extract::<usize>()
                .map_err(|_| bad("a non-negative integer"))
        };
        let float = || value.extract::<f32>().map_err(|_| bad("a number"));
        match name.as_str() {
            "rollout_steps" => s.rollout_steps = int()?,
            "epochs" => s.epochs = int()?,
            "minibatches" => s.minibatches = int()?,
            "learning_rate" => s.learning_rate = float()?,
            "target_kl" => s.target_kl = float()?,
            "gamma" => s.gamma = float()?,
            "gae_lambda" => s.gae_lambda = float()?,
            "clip" => s.clip = float()?,
            "hidden" => {
                s.hidden = value
                    .extract::<Vec<usize>>()
                    .map_err(|_| bad("a sequence of positive integer widths"))?;
            }
            "max_grad_norm" => s.max_grad_norm = float()?,
            "initial_log_std" => s.initial_log_std = float()?,
            _ => {
                return Err(py_error(
                    py,
                    Kind::Config,
                    format!(
                        "unknown PPO setting {name:?}; allowed: {}",
                        SETTING_NAMES.join(", ")
                    ),
                ));
            }
        }
    }
    guard(py, || s.check())?;
    Ok(s)
}

/// A trained policy: `act(observations)` gives the mean actions, clamped to [-1, 1].
#[pyclass(name = "NativePpoPolicy", module = "quadgym._core", frozen)]
pub struct PyPpoPolicy(PpoPolicy);

#[pymethods]
impl PyPpoPolicy {
    /// The mean action of every row of `observations` (rows, observation_size), float32.
    fn act<'py>(
        &self,
        py: Python<'py>,
        observations: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (o, a) = (self.0.observation_size(), self.0.action_size());
        let shape = observations.shape();
        if shape.len() != 2 || shape[1] != o {
            return Err(py_error(
                py,
                Kind::Config,
                format!("observations must have shape (rows, {o}), got {shape:?}"),
            ));
        }
        let rows = shape[0];
        let flat: Vec<f32> = observations.as_array().iter().copied().collect();
        let out = guard(py, || self.0.act(&flat))?;
        PyArray1::from_vec(py, out).reshape([rows, a])
    }

    #[getter]
    fn observation_size(&self) -> usize {
        self.0.observation_size()
    }

    #[getter]
    fn action_size(&self) -> usize {
        self.0.action_size()
    }

    /// The Gaussian policy's standard deviation per action at the end of training.
    #[getter]
    fn action_std(&self) -> Vec<f32> {
        self.0.action_std()
    }

    /// The log standard deviations as trained, one per action.
    #[getter]
    fn log_std(&self) -> Vec<f32> {
        self.0.log_std().to_vec()
    }

    /// The mean network's layers: `(weights (inputs, outputs), biases (outputs,))` float32 arrays each.
    fn layers<'py>(&self, py: Python<'py>) -> PyResult<Vec<LayerArrays<'py>>> {
        layer_arrays(py, self.0.network())
    }

    /// The observation standardisation's running `(mean, variance, count)` (float64).
    fn observation_statistics<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, f64) {
        let (mean, var, count) = self.0.observation_statistics();
        (
            PyArray1::from_slice(py, mean),
            PyArray1::from_slice(py, var),
            count,
        )
    }
}

type LayerArrays<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f32>>);

fn layer_arrays<'py>(py: Python<'py>, net: &Network) -> PyResult<Vec<LayerArrays<'py>>> {
    let sizes = net.sizes();
    net.layers()
        .into_iter()
        .enumerate()
        .map(|(l, (w, b))| {
            let weights = PyArray1::from_slice(py, w).reshape([sizes[l], sizes[l + 1]])?;
            Ok((weights, PyArray1::from_slice(py, b)))
        })
        .collect()
}

/// One training run: `(policy, curve, stats)`; the curve holds `(timesteps, episode_return, episode_length,
/// wall_secs, success)` per finished episode, `stats` `steps_done`, `wall_secs`, `env_secs`, `update_secs`,
/// `value_layers` (the value network's, as `NativePpoPolicy.layers` gives the policy's) and `settings` (those
/// trained with, defaults filled in).
/// `on_update(steps_done, training_secs, policy)` is called after every update but the last, with the GIL; its
/// time is not counted in the seconds reported, and what it raises stops the training and is raised here.
#[pyfunction]
#[pyo3(signature = (spec, steps, n_envs, seed, settings=None, env_threads=None, on_update=None))]
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
pub fn train_native_ppo<'py>(
    py: Python<'py>,
    spec: PyRef<'_, PyEnvSpec>,
    steps: &Bound<'py, PyAny>,
    n_envs: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    settings: Option<&Bound<'py, PyDict>>,
    env_threads: Option<&Bound<'py, PyAny>>,
    on_update: Option<Py<PyAny>>,
) -> PyResult<(
    PyPpoPolicy,
    Vec<(u64, f64, u32, f64, Option<bool>)>,
    Bound<'py, PyDict>,
)> {
    let steps = args::count(py, "steps", steps)? as u64;
    let n_envs = args::count(py, "n_envs", n_envs)?;
    let env_threads = env_threads.map_or(Ok(1), |t| args::count(py, "threads", t))?;
    let seed = args::seed(py, Some(seed), "")?.unwrap_or(0);
    let settings = settings_from(py, settings)?;
    let config = spec.config.clone();
    // The training runs on a thread of its own while this one, the interpreter's, waits with the GIL released
    // and looks for signals every 50 ms (only the main thread runs Python's signal handlers): a Ctrl-C sets
    // `stop`, which ends the training at its next update, and is raised here.
    let stop = AtomicBool::new(false);
    let raised: Mutex<Option<PyErr>> = Mutex::new(None);
    let fail = |e: PyErr| {
        if let Ok(mut slot) = raised.lock() {
            slot.get_or_insert(e);
        }
        quadgym_baselines::Error::InvalidArgument {
            flag: "on_update",
            message: "the training was stopped from Python".into(),
        }
    };
    let outcome = std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        let (stop, fail, on_update, settings) = (&stop, &fail, &on_update, &settings);
        scope.spawn(move || {
            let mut callback =
                |done: u64, secs: f64, policy: PpoPolicy| -> quadgym_baselines::Result<()> {
                    if stop.load(Ordering::Relaxed) {
                        return Err(fail(PyKeyboardInterrupt::new_err("training interrupted")));
                    }
                    let Some(f) = on_update else { return Ok(()) };
                    Python::attach(|py| {
                        let policy = Py::new(py, PyPpoPolicy(policy)).map_err(fail)?;
                        f.call1(py, (done, secs, policy)).map(drop).map_err(fail)
                    })
                };
            let result = catch_unwind(AssertUnwindSafe(|| {
                ppo::train(
                    config,
                    Arc::new(PaperExperts),
                    steps,
                    n_envs,
                    seed,
                    settings,
                    env_threads,
                    &mut callback,
                )
            }));
            let _ = tx.send(result);
        });
        let mut rx = rx;
        loop {
            // The receiver goes into the GIL-free wait and comes back (it cannot be shared across threads).
            let (back, received) = py.detach(move || {
                let received = rx.recv_timeout(Duration::from_millis(50));
                (rx, received)
            });
            rx = back;
            match received {
                Ok(result) => break result,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        stop.store(true, Ordering::Relaxed);
                        if let Ok(mut slot) = raised.lock() {
                            *slot = Some(e);
                        }
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    break Err(Box::new("the training thread ended without a result"));
                }
            }
        }
    });
    if let Some(e) = raised.into_inner().ok().flatten() {
        return Err(e);
    }
    // A panic of the training thread is raised again here, where `guard` turns it into an InternalError.
    let trained = guard(py, || match outcome {
        Ok(result) => result,
        Err(panic) => std::panic::resume_unwind(panic),
    })?;
    let stats = PyDict::new(py);
    stats.set_item("steps_done", trained.steps_done)?;
    stats.set_item("wall_secs", trained.wall_secs)?;
    stats.set_item("env_secs", trained.env_secs)?;
    stats.set_item("update_secs", trained.update_secs)?;
    stats.set_item("value_layers", layer_arrays(py, &trained.value)?)?;
    stats.set_item("settings", settings_dict(py, &settings)?)?;
    let curve = trained
        .curve
        .iter()
        .map(|c| {
            (
                c.timesteps,
                c.episode_return,
                c.length,
                c.wall_secs,
                c.success,
            )
        })
        .collect();
    Ok((PyPpoPolicy(trained.policy), curve, stats))
}
