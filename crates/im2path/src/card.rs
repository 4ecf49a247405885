//! The model card, `model.json`: what a model folder's weights are, what they were trained on
//! and what they measured. `cargo xtask ship` writes it; `verifier` and `reader` add their
//! records to it; the evaluations read the training data from it.
//!
//! Versions: 1 (no `format_version` field; every card shipped before the card was typed) and
//! 2 (this layout, which adds the field). Both read into [`ModelCard`].

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Error;

/// The `format` every card names.
pub const MODEL_CARD_FORMAT: &str = "im2path-model";
/// The layout [`ModelCard::write`] writes.
pub const MODEL_CARD_VERSION: u32 = 2;
/// The file a model folder's card is in.
pub const MODEL_CARD_FILE: &str = "model.json";

fn first_version() -> u32 {
    1
}

/// A model folder's `model.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    /// Always [`MODEL_CARD_FORMAT`].
    pub format: String,
    /// The layout (1 where the field is absent).
    #[serde(default = "first_version")]
    pub format_version: u32,
    /// The folder's name when it was shipped.
    pub name: Option<String>,
    /// What the weights file is.
    pub weights: String,
    /// The frame the network's paths are in.
    pub frame: nets::Frame,
    /// The network.
    pub net: nets::NetConfig,
    /// Its trainable parameters.
    pub parameters: usize,
    /// Its layer table.
    pub layers: Vec<nets::Layer>,
    /// The DMP constants of its primitives.
    pub dmp_config: dmp::Config,
    /// The targets' standardization.
    pub standardizer: nets::Standardizer,
    /// The training run's configuration.
    pub train: nets::TrainConfig,
    /// Epochs the run trained.
    pub epochs_run: usize,
    /// The data it was trained on.
    pub dataset: TrainingData,
    /// Its figure on the training dataset's test split.
    pub test_split: TestSplit,
    /// The generated scenes' figures (`experiments::scenes::CellResult`, as that check wrote
    /// them; empty for a model that does not read photos).
    #[serde(default)]
    pub scenes: Vec<serde_json::Value>,
    /// The small generated check set the test suite re-measures.
    pub check: Check,
    /// The machine it was shipped on.
    pub machine: String,
    /// The verifier's record, when the folder has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verifier: Option<PartRecord>,
    /// The reader's record, when the folder has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reader: Option<PartRecord>,
    /// The reader ensemble's further networks (`nets::reader_member_file`, in order), whose
    /// probabilities are averaged with the reader's; empty for one network.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reader_members: Vec<PartRecord>,
    /// The ensemble's further networks (`nets::member_file`), whose raw outputs are averaged
    /// with the first's; empty for one network.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub members: Vec<MemberRecord>,
}

/// One further network of an ensemble model folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MemberRecord {
    /// Its weights file in the folder.
    pub file: String,
    /// The run folder it was exported from.
    pub run: PathBuf,
    /// Its training run's configuration (the seed is what differs).
    pub train: nets::TrainConfig,
    /// Its training data's hash.
    pub dataset_hash: String,
}

/// The data a model was trained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingData {
    /// The folder it was read from.
    pub folder: PathBuf,
    /// The dataset's content hash (the weights' metadata holds the same).
    pub hash: String,
    /// The dataset's manifest without its split indices (tens of thousands of numbers;
    /// the dataset's own manifest has them). [`TrainingData::manifest`] reads it.
    pub manifest: serde_json::Value,
}

impl TrainingData {
    /// The training dataset's manifest, its splits empty (`synth::trained_on_draw` draws
    /// them again).
    pub fn manifest(&self) -> Result<synth::Manifest, serde_json::Error> {
        let mut m = self.manifest.clone();
        if let Some(o) = m.as_object_mut() {
            o.insert("splits".into(), serde_json::json!({ "train": [], "validation": [], "test": [] }));
        }
        serde_json::from_value(m)
    }
}

/// The network's own output, unsnapped, on the training dataset's test split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TestSplit {
    /// Both DTW figures over the split.
    pub dtw_px: metrics::DtwSummary,
    /// The same per digit.
    pub per_digit: std::collections::BTreeMap<String, metrics::DtwSummary>,
    /// The figures' unit.
    pub unit: String,
}

/// The generated check set a card records and the test suite measures again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// The dataset kind drawn.
    pub kind: synth::DatasetKind,
    /// Samples per digit.
    pub per_digit: usize,
    /// Its seed.
    pub seed: u64,
    /// The mean DTW, px.
    pub dtw_px_mean: f64,
}

/// A crop classifier's record (the verifier's or the reader's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartRecord {
    /// Its weights file in the folder.
    pub file: String,
    /// Its layer table.
    pub layers: Vec<nets::Layer>,
    /// Its trainable parameters.
    pub parameters: usize,
    /// The command that trained it.
    pub command: String,
    /// Its training record, as the command wrote it.
    pub training: serde_json::Value,
    /// Its held-out scores, as the command wrote them.
    pub validation: serde_json::Value,
}

impl PartRecord {
    /// The record of a classifier with `layers` in `file`, trained by `command`, with its
    /// tool's `training` and `validation` records; its parameter count from its layers.
    pub fn new(
        file: &str,
        layers: Vec<nets::Layer>,
        command: &str,
        training: &impl Serialize,
        validation: &impl Serialize,
    ) -> Result<PartRecord, serde_json::Error> {
        Ok(PartRecord {
            file: file.into(),
            parameters: nets::parameter_count(&layers),
            layers,
            command: command.into(),
            training: serde_json::to_value(training)?,
            validation: serde_json::to_value(validation)?,
        })
    }
}

impl ModelCard {
    /// The card of the model folder `dir`; `Ok(None)` where it has none (a training run).
    pub fn read(dir: &Path) -> Result<Option<ModelCard>, Error> {
        let file = dir.join(MODEL_CARD_FILE);
        let text = match std::fs::read_to_string(&file) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::Card { path: file, message: e.to_string() }),
        };
        ModelCard::parse(&text).map(Some).map_err(|message| Error::Card { path: file, message })
    }

    /// A card from its text: any version this crate reads.
    pub fn parse(text: &str) -> Result<ModelCard, String> {
        let card: ModelCard = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if card.format != MODEL_CARD_FORMAT {
            return Err(format!("format is {:?}, not {MODEL_CARD_FORMAT:?}", card.format));
        }
        if card.format_version == 0 || card.format_version > MODEL_CARD_VERSION {
            return Err(format!("format_version {} is not one this version reads (1 to {MODEL_CARD_VERSION})", card.format_version));
        }
        Ok(card)
    }

    /// The card as [`ModelCard::write`] writes it, at [`MODEL_CARD_VERSION`].
    pub fn to_json(&self) -> String {
        let card = ModelCard { format_version: MODEL_CARD_VERSION, ..self.clone() };
        serde_json::to_string_pretty(&card).expect("a card is plain data") + "\n"
    }

    /// Writes the card into `dir` at [`MODEL_CARD_VERSION`], atomically (a temporary file,
    /// then a rename: a killed write leaves the old card).
    pub fn write(&self, dir: &Path) -> Result<(), Error> {
        let file = dir.join(MODEL_CARD_FILE);
        let tmp = dir.join(format!(".{MODEL_CARD_FILE}.tmp"));
        let fail = |e: std::io::Error| Error::Card { path: file.clone(), message: e.to_string() };
        std::fs::write(&tmp, self.to_json()).map_err(fail)?;
        std::fs::rename(&tmp, &file).map_err(fail)
    }
}
