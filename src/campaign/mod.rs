//! Campaign files: parse (TOML, unknown keys rejected), validate (ranges, references; errors
//! name the file, the key and the fix), and resolve into the model's SI structs at the campaign's
//! scale. The vessel file may be written at another scale; it is converted by Froude scaling.

pub mod calibration;
mod capability;
mod checks;
pub mod controller;
pub mod schema;
pub mod sweep;
mod vessel;
use checks::{check_header, check_lists, check_methods, check_time_step};

use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

use crate::model::MAX_THRUSTERS;
use crate::scenario::matrix::{self, Realisation};
use crate::scenario::{Case, CaseLabels, Method, Scenario, ScenarioError};

use crate::io::Sources;
use crate::model::thrusters::ThrustLoss;
use crate::model::waves::{Jonswap, Spreading};
use crate::model::{Condition, Current, Gust, Holding, Settings, Vessel, Waves, Wind};
use crate::scenario::effects::{self, Applied};
use crate::units::{DataScale, Froude};
use schema::VesselFile;
pub use schema::{CampaignFile, Scale};

/// A problem with a campaign or vessel file.
#[derive(Debug, Error)]
pub enum CampaignError {
    /// (The OS error is said in the message, not also as a `source`, so a chain says it once.)
    #[error("cannot read {file}: {cause}")]
    Io { file: PathBuf, cause: std::io::Error },
    #[error("{file}: {message}")]
    Syntax { file: PathBuf, message: String },
    #[error("{file}: key `{key}`: {message}. Fix: {fix}")]
    Invalid {
        file: PathBuf,
        key: String,
        message: String,
        fix: String,
    },
    #[error("{file}: key `{key}`: {cause}")]
    Wamit {
        file: PathBuf,
        key: String,
        cause: crate::hydro::WamitError,
    },
}

/// Whether a label can be part of a file name inside the output folder: ASCII letters, digits,
/// `_`, `-` and `.` (not first), so it can never name a path elsewhere.
pub(crate) fn is_file_name_safe(label: &str) -> bool {
    !label.is_empty()
        && !label.starts_with('.')
        && label.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
}

pub(crate) fn invalid(file: &Path, key: &str, message: impl Into<String>, fix: impl Into<String>) -> CampaignError {
    CampaignError::Invalid {
        file: file.to_path_buf(),
        key: key.into(),
        message: message.into(),
        fix: fix.into(),
    }
}

/// Check `value > 0` (and finite).
pub(crate) fn positive(file: &Path, key: &str, value: f64) -> Result<f64, CampaignError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(invalid(
            file,
            key,
            format!("must be a positive number, found {value}"),
            "give a value greater than zero",
        ))
    }
}

pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(file: &Path) -> Result<(T, String), CampaignError> {
    let text = crate::io::read_input(file).map_err(|cause| CampaignError::Io {
        file: file.to_path_buf(),
        cause,
    })?;
    Ok((parse_toml(file, &text)?, text))
}

/// Parse a TOML file into `T`: syntax and type errors name the key and add the fix, and every
/// number must be finite (TOML allows `nan` and `inf`; no dpmc input means either).
fn parse_toml<T: serde::de::DeserializeOwned>(file: &Path, text: &str) -> Result<T, CampaignError> {
    let syntax = |e: toml::de::Error| CampaignError::Syntax {
        file: file.to_path_buf(),
        message: with_fix(&e),
    };
    let value: toml::Value = toml::from_str(text).map_err(syntax)?;
    if let Some((key, v)) = non_finite(&value, String::new()) {
        return Err(invalid(
            file,
            &key,
            format!("is {v}"),
            "give a finite number (TOML's nan and inf mean nothing here)",
        ));
    }
    toml::from_str(text).map_err(syntax)
}

/// The first non-finite number in a TOML tree, with its key path.
fn non_finite(v: &toml::Value, path: String) -> Option<(String, f64)> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Some((path, *f)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            non_finite(v, p)
        }),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, v)| non_finite(v, format!("{path}[{i}]"))),
        _ => None,
    }
}

/// A TOML error's text, with the fix for the usual type mistakes.
fn with_fix(e: &toml::de::Error) -> String {
    let msg = e.message();
    let fix = if msg.contains("expected f64") || msg.contains("expected a number") {
        Some("write a number without quotes, e.g. 1.5")
    } else if msg.contains("expected u32") || msg.contains("expected u64") || msg.contains("expected usize") {
        Some("write a whole number without quotes, e.g. 20")
    } else if msg.contains("expected a boolean") {
        Some("write true or false, without quotes")
    } else if msg.contains("expected a string") || msg.contains("expected a borrowed string") {
        Some("write text in double quotes, e.g. \"dp\"")
    } else if msg.contains("expected a sequence") || msg.contains("expected an array") {
        Some("write a list in brackets, e.g. [0.0, 45.0, 90.0]")
    } else if msg.contains("unknown field") {
        Some("remove the key or correct its spelling (the expected keys are listed above)")
    } else if msg.contains("missing field") {
        Some("add the key (see campaigns/drillship-1to40.toml for a complete example)")
    } else if msg.contains("unknown variant") {
        Some("use one of the values listed above")
    } else {
        None
    };
    match fix {
        Some(f) => format!("{}\nFix: {f}", e.to_string().trim_end()),
        None => e.to_string().trim_end().to_string(),
    }
}

/// A validated campaign file: its text (for the manifest and the resume fingerprint) and the
/// [`Scenario`] it resolves to.
#[derive(Clone, Debug)]
pub struct Campaign {
    pub path: PathBuf,
    pub text: String,
    pub vessel_path: PathBuf,
    pub vessel_text: String,
    /// Data files the campaign read (the WAMIT run), each with a hash of its contents as read
    /// at load time (size and FNV-1a): they go into the fingerprint and the manifest.
    pub data_files: Vec<(PathBuf, String)>,
    pub spec: CampaignFile,
    pub scenario: Scenario,
}

impl Campaign {
    /// Read and resolve a campaign file.
    pub fn load(path: &Path) -> Result<Self, CampaignError> {
        let text = crate::io::read_input(path).map_err(|cause| CampaignError::Io {
            file: path.to_path_buf(),
            cause,
        })?;
        Self::resolve(&text, path, path.parent().unwrap_or(Path::new(".")))
    }

    /// Resolve campaign text as if read from a file in `base_dir` (the vessel path is relative
    /// to it); errors name `<base_dir>/<campaign name>.toml`.
    pub fn from_str(text: &str, base_dir: &Path) -> Result<Self, CampaignError> {
        let label = base_dir.join("(campaign text)");
        Self::resolve(text, &label, base_dir)
    }

    fn resolve(text: &str, file: &Path, base_dir: &Path) -> Result<Self, CampaignError> {
        Self::resolve_file(parse_toml(file, text)?, text.to_string(), file, base_dir)
    }

    /// Resolve a parsed campaign file (`text` is its source, kept for the fingerprint).
    fn resolve_file(mut spec: CampaignFile, text: String, file: &Path, base_dir: &Path) -> Result<Self, CampaignError> {
        let c = &spec.campaign.clone();
        let t = &spec.time.clone();
        let rho = check_header(file, &spec)?;
        let to_full_scale = c.to_full_scale();
        let vessel_path = base_dir.join(&spec.vessel);
        let (vessel, vessel_text, vessel_file, data_files) = vessel::load(&vessel_path, &spec, rho)?;
        if vessel.thrusters.len() > MAX_THRUSTERS {
            return Err(invalid(
                &vessel_path,
                "thruster",
                format!(
                    "{} thrusters; dpmc takes at most {MAX_THRUSTERS}",
                    vessel.thrusters.len()
                ),
                "model at most 8 thrusters (combine identical neighbours into one)",
            ));
        }
        let sweep_points = match spec.sweep.as_ref().map(|s| s.base_gain_set.clone()) {
            Some(base) => {
                let g = spec
                    .gains
                    .get(&base)
                    .or_else(|| vessel_file.gains.get(&base))
                    .cloned()
                    .ok_or_else(|| {
                        invalid(
                            file,
                            "sweep.base_gain_set",
                            format!("no gain set `{base}` in the campaign or {}", vessel_path.display()),
                            "name a [gains.<name>] of either file",
                        )
                    })?;
                sweep::expand(&mut spec, &g).map_err(|(k, m, f)| invalid(file, &k, m, f))?
            }
            None => Vec::new(),
        };
        let spec = spec;
        check_lists(file, &spec)?;
        check_methods(file, &spec, &vessel_file, &vessel_path)?;
        let settings = Settings {
            dt: t.dt_s,
            warmup: t.warmup_s,
            duration: t.duration_s,
            campaign_seed: c.seed,
            initial_offset: None,
            synthesis: Default::default(),
            exceedance_radius: c.exceedance_radius_fs_m / to_full_scale.length(1.0),
        };
        let cases = build_cases(
            &spec,
            &CaseInputs {
                file,
                vessel: &vessel,
                vessel_file: &vessel_file,
                vessel_path: &vessel_path,
                sweep_points: &sweep_points,
                to_full_scale: &to_full_scale,
            },
        )?;
        let mut cases = cases;
        apply_wave_overrides(file, &spec, &mut cases)?;
        let mut scenario = Scenario {
            name: c.name.clone(),
            vessels: vec![Arc::new(vessel)],
            cases,
            settings,
            to_full_scale,
            seeds: c.seeds,
            max_realisations: c.max_realisations,
        };
        let effects = effects::parse(&spec.effects).map_err(|e| {
            invalid(
                file,
                "effects",
                e.to_string(),
                "use `dpmc effects` names, e.g. effects = [\"thrust_efficiency=0.93\"]",
            )
        })?;
        scenario = effects::apply_all(&scenario, &effects);
        check_time_step(file, &scenario)?;
        if let Some(cap) = &spec.capability {
            cap.validate()
                .map_err(|(key, message, fix)| invalid(file, &format!("capability.{key}"), message, fix))?;
        }
        // A user's controller library and its configuration are inputs as the database is.
        let data_files = data_files
            .into_iter()
            .chain(spec.dp.controller.iter().flat_map(|c| controller::files(c, file)));
        Ok(Self {
            path: file.to_path_buf(),
            text,
            vessel_path,
            vessel_text,
            data_files: data_files
                .map(|f| {
                    let hash = content_hash(&f);
                    (f, hash)
                })
                .collect(),
            spec,
            scenario,
        })
    }

    /// The campaign's source texts, and the content hash of every data file it read: what a
    /// run's results depend on beyond the scenario (its fingerprint and manifest).
    pub fn sources(&self) -> Sources {
        let mut texts = vec![
            ("campaign_file".into(), self.text.clone()),
            ("vessel_file".into(), self.vessel_text.clone()),
        ];
        for (f, hash) in &self.data_files {
            let name = f
                .file_name()
                .map_or(f.display().to_string(), |n| n.to_string_lossy().into());
            texts.push((format!("data:{name}"), hash.clone()));
        }
        Sources {
            origin: std::fs::canonicalize(&self.path)
                .unwrap_or(self.path.clone())
                .display()
                .to_string(),
            texts,
        }
    }

    /// The campaign with `--effect` flags applied to its scenario. The effects are inputs, so
    /// they go into the fingerprint and the manifest (as a comment in the campaign text).
    pub fn with_effects(mut self, effects: &[String]) -> Result<Self, effects::EffectError> {
        if !effects.is_empty() {
            let fx = effects::parse(effects)?;
            self.scenario = effects::apply_all(&self.scenario, &fx);
            self.spec.effects.extend(effects.iter().cloned());
            self.text
                .push_str(&format!("\n# --effect {}\n", effects.join(" --effect ")));
        }
        Ok(self)
    }

    /// The calibration in `path` (a diagnosis.json), checked against this campaign: refused
    /// where the campaign (its `effects` or --effect) already sets one of its effects.
    pub fn load_calibration(&self, path: &Path) -> Result<calibration::Calibration, CampaignError> {
        let cal = calibration::load(path)?;
        if cal.effects.is_empty() {
            return Err(invalid(
                path,
                "effects",
                "is empty: the diagnosis named no effect, so there is nothing to calibrate",
                "run the campaign without --calibration",
            ));
        }
        // Every effect the campaign sets (its `effects` and --effect), parsed when it loaded.
        let set: Vec<String> = effects::parse(&self.spec.effects)
            .map(|v| v.into_iter().map(|a| a.name).collect())
            .unwrap_or_default();
        for e in &cal.effects {
            if set.contains(&e.point.name) {
                return Err(invalid(
                    &self.path,
                    "effects",
                    format!(
                        "the campaign (or --effect) already sets `{}`, which {} calibrates",
                        e.point.name,
                        path.display()
                    ),
                    "run the campaign the diagnosis calibrated, without that effect in `effects` or --effect",
                ));
            }
        }
        Ok(cal)
    }

    /// This campaign run at a calibration's point values and `draws` draws from its fitted
    /// distribution (`scenario::calibration`), with the calibration file in the sources (so a
    /// resumed run checks it).
    pub fn with_calibration(
        mut self,
        path: &Path,
        draws: usize,
    ) -> Result<(Self, calibration::Calibration), CampaignError> {
        let cal = self.load_calibration(path)?;
        if draws == 0 && cal.dimensions() > 0 {
            return Err(invalid(
                path,
                "--calibration-draws",
                "is 0",
                "give at least 2 draws (8 by default)",
            ));
        }
        let bytes = crate::io::read_input_bytes(path).map_err(|cause| CampaignError::Io {
            file: path.to_path_buf(),
            cause,
        })?;
        self.data_files
            .push((path.to_path_buf(), crate::io::sha256_hex(&bytes)));
        self.text.push_str(&format!(
            "\n# --calibration {} --calibration-draws {draws}\n",
            path.display()
        ));
        self.scenario = cal.scenario(&self.scenario, draws);
        Ok((self, cal))
    }

    /// The scale conversion of measured data stated against this campaign.
    pub fn data_scale(&self) -> DataScale {
        let cs = &self.spec.campaign;
        DataScale {
            lambda: self.scenario.to_full_scale.length,
            g: cs.g,
            density_ratio: cs.rho_water_full / cs.rho_water_model,
        }
    }

    /// A runnable campaign file that sets `effects` (the diagnosis's named effects) instead of
    /// this campaign's, with the vessel path made absolute, serialised from the campaign's
    /// structure (`calibrated.toml`); and the campaign it resolves to.
    pub fn calibrated(&self, effects: &[Applied]) -> Result<(String, Campaign), CampaignError> {
        let mut f = self.spec.clone();
        f.vessel = std::fs::canonicalize(&self.vessel_path)
            .unwrap_or(self.vessel_path.clone())
            .display()
            .to_string();
        f.effects = effects
            .iter()
            .flat_map(|a| a.parameters.iter().map(move |(k, v)| format!("{}.{k}={v}", a.name)))
            .collect();
        let body = toml::to_string(&f).map_err(|e| CampaignError::Syntax {
            file: self.path.clone(),
            message: format!("cannot write the calibrated campaign: {e}"),
        })?;
        let text = format!(
            "# Calibrated by `dpmc diagnose` from {}: the named effects are set in `effects`.\n{body}",
            self.path.display()
        );
        let base_dir = self.path.parent().unwrap_or(Path::new("."));
        let c = Self::resolve_file(f, text.clone(), &self.path, base_dir)?;
        Ok((text, c))
    }

    /// The realisation matrix with `seeds` per case; a matrix over the guard names the key.
    pub fn realisations(&self, seeds: u32) -> Result<Vec<Realisation>, CampaignError> {
        self.scenario.realisations(seeds).map_err(|e| match e {
            ScenarioError::TooLarge { .. } => invalid(
                &self.path,
                "campaign.max_realisations",
                e.to_string(),
                "use fewer seeds, headings or environments, or raise max_realisations",
            ),
            ScenarioError::NoSeeds { .. } => invalid(
                &self.path,
                "campaign.seeds",
                "must be at least 1",
                "use --seeds 1 or more",
            ),
            other => invalid(&self.path, "vessel", other.to_string(), "check the vessel file"),
        })
    }
}

/// The environment's waves: its own, else the campaign default, unless `no_waves`.
fn env_waves(spec: &CampaignFile, ei: usize) -> Option<&schema::WaveSpec> {
    let env = &spec.environments[ei];
    if env.no_waves {
        None
    } else {
        env.waves.as_ref().or(spec.waves.as_ref())
    }
}

fn env_peak(spec: &CampaignFile, ei: usize) -> Option<f64> {
    env_waves(spec, ei).map(|w| 2.0 * std::f64::consts::PI / w.tp_s)
}

fn direction(heading_deg: f64, dir_deg: f64, rel: schema::RelativeTo) -> f64 {
    match rel {
        schema::RelativeTo::Bow => dir_deg.to_radians(),
        schema::RelativeTo::Waves => (heading_deg + dir_deg).to_radians(),
    }
}

fn environment(
    spec: &CampaignFile,
    file: &Path,
    ei: usize,
    heading_deg: f64,
    holding: Holding,
    to_full: &Froude,
) -> Result<(Condition, String), CampaignError> {
    let env = &spec.environments[ei];
    let key = |k: &str| format!("environment[{ei}] ({}).{k}", env.name);
    let waves = match env_waves(spec, ei) {
        None => None,
        Some(w) => {
            let k = if env.waves.is_some() {
                key("waves")
            } else {
                "waves".to_string()
            };
            positive(file, &format!("{k}.hs_m"), w.hs_m)?;
            positive(file, &format!("{k}.tp_s"), w.tp_s)?;
            positive(file, &format!("{k}.gamma"), w.gamma)?;
            if let Some(n) = w.components.filter(|&n| n == 0 || n > 1_000_000) {
                return Err(invalid(
                    file,
                    &format!("{k}.components"),
                    format!("a cap of {n} components"),
                    "leave `components` out (every grid frequency of the record), or cap at 1 to 1,000,000",
                ));
            }
            if !(w.omega_min_factor > 0.0 && w.omega_max_factor > w.omega_min_factor) {
                return Err(invalid(
                    file,
                    &format!("{k}.omega_min_factor"),
                    "needs 0 < omega_min_factor < omega_max_factor",
                    "use e.g. 0.6 and 3.5",
                ));
            }
            let spectrum = Jonswap::new(w.hs_m, w.tp_s, w.gamma);
            let wp = spectrum.peak_omega();
            let spreading = match w.spreading_s {
                Some(s) => Some(Spreading::new(positive(file, &format!("{k}.spreading_s"), s)?)),
                None => None,
            };
            Some(Waves {
                band: [w.omega_min_factor * wp, w.omega_max_factor * wp],
                components: w.components,
                drift_damping: if w.drift_damping { 1.0 } else { 0.0 },
                spectrum,
                spreading,
                direction: heading_deg.to_radians(),
            })
        }
    };
    let mut label = "none".to_string();
    let wind = match &env.wind {
        None => None,
        Some(w) => {
            if !(w.speed_mps >= 0.0) {
                return Err(invalid(
                    file,
                    &key("wind.speed_mps"),
                    "must be zero or positive",
                    "give the mean wind speed in m/s at the campaign scale",
                ));
            }
            label = w
                .label
                .clone()
                .unwrap_or_else(|| format!("{}mps_{}deg", w.speed_mps, w.direction_deg));
            let gust = (w.gusts || w.gust_components.is_some_and(|n| n > 0)).then(|| Gust {
                mean_speed_fs: to_full.velocity(w.speed_mps),
                height_fs: w.gust_height_fs_m,
                to_full: *to_full,
                components: w.gust_components,
            });
            Some(Wind {
                speed: w.speed_mps,
                direction: direction(heading_deg, w.direction_deg, w.relative_to),
                gust,
            })
        }
    };
    let current = match &env.current {
        None => None,
        Some(c) => {
            if !(c.speed_mps >= 0.0) {
                return Err(invalid(
                    file,
                    &key("current.speed_mps"),
                    "must be zero or positive",
                    "give the current speed in m/s at the campaign scale",
                ));
            }
            Some(Current {
                speed: c.speed_mps,
                direction: direction(heading_deg, c.direction_deg, c.relative_to),
            })
        }
    };
    Ok((
        Condition {
            holding,
            waves,
            wind,
            current,
        },
        label,
    ))
}

/// A data file's size and content hash (FNV-1a 64), the way the fingerprint records it.
fn content_hash(path: &Path) -> String {
    match crate::io::read_input_bytes(path) {
        Ok(bytes) => format!(
            "{} bytes, fnv1a64 {:016x}",
            bytes.len(),
            crate::io::fingerprint(&[&bytes])
        ),
        Err(e) => format!("unreadable ({e})"),
    }
}

/// The loss effects a campaign switches on, in a fixed order.
pub(crate) fn losses(spec: &schema::LossSpec, vessel: &Vessel, file: &Path) -> Result<Vec<ThrustLoss>, CampaignError> {
    let mut out = Vec::new();
    let frac = |key: &str, v: f64| {
        if v > 0.0 && v <= 1.0 {
            Ok(v)
        } else {
            Err(invalid(
                file,
                key,
                format!("efficiency {v} is outside (0, 1]"),
                "give a fraction, e.g. 0.93",
            ))
        }
    };
    if let Some(e) = spec.uniform_efficiency {
        out.push(ThrustLoss::UniformEfficiency {
            efficiency: frac("dp.losses.uniform_efficiency", e)?,
        });
    }
    if let Some(e) = spec.thruster_hull {
        out.push(ThrustLoss::ThrusterHull {
            efficiency: frac("dp.losses.thruster_hull", e)?,
        });
    }
    if spec.thruster_interaction {
        out.push(ThrustLoss::ThrusterInteraction {
            pairs: crate::model::thrusters::InteractionPair::all(&vessel.thrusters),
        });
    }
    if let Some(k) = spec.inflow_kt_slope {
        if !(0.0..=3.0).contains(&k) {
            return Err(invalid(
                file,
                "dp.losses.inflow_kt_slope",
                format!("{k} is outside [0, 3]"),
                "give the slope of K_T / K_T0 against J, e.g. 1.2 (0 switches it off)",
            ));
        }
        if k > 0.0 {
            out.push(ThrustLoss::Inflow { kt_slope: k });
        }
    }
    Ok(out)
}

/// What the cases are built from besides the campaign file.
struct CaseInputs<'a> {
    file: &'a Path,
    vessel: &'a Vessel,
    vessel_file: &'a VesselFile,
    vessel_path: &'a Path,
    sweep_points: &'a sweep::Points,
    to_full_scale: &'a Froude,
}

/// One case per cell of the matrix (methods x headings x environments x gain sets): its holding
/// system, condition, labels and sweep parameters.
fn build_cases(spec: &CampaignFile, inp: &CaseInputs) -> Result<Vec<Case>, CampaignError> {
    let cells = matrix::cells(
        spec.methods.len(),
        spec.headings_deg.len(),
        spec.environments.len(),
        spec.gain_sets.len(),
        |m| Method::is_dp(&spec.methods[m]),
    );
    let mut cases = Vec::with_capacity(cells.len());
    for cell in cells {
        let method = &spec.methods[cell.method];
        let heading = spec.headings_deg[cell.heading];
        let ei = cell.environment;
        let gain_set = cell.gain_set.map(|g| &spec.gain_sets[g]);
        let holding = match gain_set {
            Some(g) => Holding::Dp(Box::new(vessel::dp_system(
                inp.vessel,
                inp.vessel_file,
                inp.vessel_path,
                spec,
                inp.file,
                g,
                env_peak(spec, ei),
            )?)),
            None => {
                // check_methods has refused every other label.
                let name = match Method::parse(method) {
                    Some(Method::Mooring(name)) => name,
                    _ => method.clone(),
                };
                let m = inp.vessel_file.mooring.get(&name).ok_or_else(|| {
                    invalid(
                        inp.file,
                        "methods",
                        format!("unknown method `{method}`"),
                        "use \"dp\" or \"mooring_<name>\"",
                    )
                })?;
                vessel::mooring_stiffness(m, inp.vessel_path, inp.vessel_file, &spec)?
            }
        };
        let (condition, wind_label) = environment(spec, inp.file, ei, heading, holding, inp.to_full_scale)?;
        cases.push(Case {
            vessel: 0,
            labels: CaseLabels {
                method: method.clone(),
                wave_heading_deg: heading,
                environment: spec.environments[ei].name.clone(),
                wind: wind_label,
                gain_set: gain_set.cloned().unwrap_or_else(|| "-".into()),
            },
            params: inp
                .sweep_points
                .iter()
                .find(|(name, _)| gain_set.is_some_and(|g| g == name))
                .map_or(Vec::new(), |(_, p)| p.clone()),
            condition,
        });
        if let (Some(case), false) = (cases.last_mut(), inp.sweep_points.is_empty()) {
            if let Holding::Dp(dp) = &mut case.condition.holding {
                sweep::apply_observer(dp, &case.params);
            }
        }
    }
    Ok(cases)
}

/// Apply the `[[wave_override]]`s to the cases they match (each must match one with waves).
/// Two headings (deg) the same modulo 360 (an override at 0 holds for a heading written 360).
fn same_heading(a: f64, b: f64) -> bool {
    let d = (a - b).rem_euclid(360.0);
    d < 1e-9 || 360.0 - d < 1e-9
}

fn apply_wave_overrides(file: &Path, spec: &CampaignFile, cases: &mut [Case]) -> Result<(), CampaignError> {
    for (oi, o) in spec.wave_overrides.iter().enumerate() {
        let key = format!("wave_override[{oi}]");
        positive(file, &format!("{key}.hs_m"), o.hs_m)?;
        positive(file, &format!("{key}.tp_s"), o.tp_s)?;
        let mut matched = 0;
        for case in cases.iter_mut() {
            let l = &case.labels;
            let hit = o.method.as_ref().is_none_or(|m| *m == l.method)
                && o.heading_deg.is_none_or(|h| same_heading(h, l.wave_heading_deg))
                && o.environment.as_ref().is_none_or(|e| *e == l.environment);
            if let (true, Some(w)) = (hit, case.condition.waves.as_mut()) {
                let (lo, hi) = (w.band[0] / w.spectrum.peak_omega(), w.band[1] / w.spectrum.peak_omega());
                w.spectrum = Jonswap::new(o.hs_m, o.tp_s, w.spectrum.gamma);
                let wp = w.spectrum.peak_omega();
                w.band = [lo * wp, hi * wp];
                matched += 1;
            }
        }
        if matched == 0 {
            return Err(invalid(
                file,
                &key,
                "matches no case with waves",
                "check its method, heading_deg and environment against the campaign's",
            ));
        }
    }
    Ok(())
}
