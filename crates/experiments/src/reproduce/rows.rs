//! The rows of the paper's Tables I and II: what each trains, where it is tested, and the
//! paper's figure for every cell (paper, section VI, Tables I and II).

use dmp::Kind;
use nets::{Arch, LossKind};
use synth::DatasetKind;

/// The test sizes of Table II's VIMEDNet rows (the paper's Fig. 3).
pub const VIMEDNET_SIZES: [usize; 6] = [60, 80, 120, 200, 360, 680];

/// One training of a table: a dataset, a network, a loss, and the sizes it is tested at.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Stable id, also the row's folder name.
    pub id: String,
    /// 1 or 2.
    pub table: u8,
    /// The network.
    pub net: Arch,
    /// The output head.
    pub head: Kind,
    /// The loss.
    pub loss: LossKind,
    /// Trained and tested on temporally scaled (TS) targets.
    pub ts: bool,
    /// Side of the training images.
    pub train_size: usize,
    /// Test sizes and the paper's (mean, std) there, px.
    pub cells: Vec<(usize, Option<(f64, f64)>)>,
}

impl Row {
    /// The dataset kind it trains on.
    pub fn kind(&self) -> DatasetKind {
        match (self.table, self.ts) {
            (1, false) => DatasetKind::Smnist,
            (1, true) => DatasetKind::SmnistTs,
            (_, false) => DatasetKind::SmnistBg,
            (_, true) => DatasetKind::SmnistTsBg,
        }
    }

    /// The id of the cell tested at `size`: the row id for Table I, `ROW@SIZE` for Table II.
    pub fn cell_id(&self, size: usize) -> String {
        if self.table == 1 { self.id.clone() } else { format!("{}@{size}", self.id) }
    }

    /// For a TS AL-DMP row, the plain row of its table with the same network, loss and size:
    /// the AL-DMP targets do not use the time schedule, so where the two datasets hold the
    /// same images and paths the two trainings are one computation.
    pub fn plain_twin(&self) -> Option<Row> {
        if !self.ts || self.head != Kind::ArcLength {
            return None;
        }
        all()
            .into_iter()
            .find(|r| !r.ts && r.table == self.table && r.net == self.net && r.head == self.head && r.loss == self.loss && r.train_size == self.train_size)
    }

    /// The paper's row label.
    pub fn label(&self) -> String {
        let data = if self.ts { "Temp. scal. s-MNIST" } else { "s-MNIST" };
        let what = match (self.head, self.loss) {
            (Kind::Time, LossKind::Param) => "DMP parameter loss",
            (Kind::Time, LossKind::Path) => "DMP trajectory loss",
            (Kind::ArcLength, LossKind::Param) => "AL-DMP parameter loss (24)",
            (Kind::ArcLength, LossKind::Path) => "AL-DMP path loss (25)",
        };
        format!("{data} & {what}")
    }
}

/// The lowercase name of a head, as in the results files.
pub fn head_name(head: Kind) -> &'static str {
    match head {
        Kind::ArcLength => "aldmp",
        Kind::Time => "dmp",
    }
}

/// The lowercase name of a loss, as in the results files.
pub fn loss_name(loss: LossKind) -> &'static str {
    match loss {
        LossKind::Param => "param",
        LossKind::Path => "path",
    }
}

/// Every row of both tables, in the paper's order.
pub fn all() -> Vec<Row> {
    let mut rows = Vec::new();
    // Table I: (head, loss, ts, IMEDNet paper, CIMEDNet paper).
    let t1: [(Kind, LossKind, bool, (f64, f64), (f64, f64)); 6] = [
        (Kind::Time, LossKind::Param, false, (0.116, 0.028), (0.116, 0.029)),
        (Kind::Time, LossKind::Path, false, (0.088, 0.016), (0.091, 0.020)),
        (Kind::Time, LossKind::Path, true, (2.279, 0.486), (2.220, 0.516)),
        (Kind::ArcLength, LossKind::Param, false, (0.264, 0.074), (0.182, 0.087)),
        (Kind::ArcLength, LossKind::Path, false, (0.059, 0.014), (0.066, 0.017)),
        (Kind::ArcLength, LossKind::Path, true, (0.059, 0.014), (0.066, 0.017)),
    ];
    for (net, pick) in [(Arch::Imednet, 0), (Arch::Cimednet, 1)] {
        for &(head, loss, ts, a, b) in &t1 {
            let id = format!("t1-{}-{}-{}{}", net.name(), head_name(head), loss_name(loss), if ts { "-ts" } else { "" });
            rows.push(Row { id, table: 1, net, head, loss, ts, train_size: 40, cells: vec![(40, Some(if pick == 0 { a } else { b }))] });
        }
    }
    // Table II columns: TS DMP trajectory, plain DMP trajectory, TS AL-DMP path.
    let columns = [(Kind::Time, true), (Kind::Time, false), (Kind::ArcLength, true)];
    let cimednet: [(usize, [(f64, f64); 3]); 3] = [
        (60, [(2.223, 0.472), (0.477, 0.198), (0.247, 0.093)]),
        (80, [(4.613, 1.761), (0.709, 0.261), (0.419, 0.164)]),
        (120, [(5.271, 1.018), (5.640, 1.042), (2.919, 2.239)]),
    ];
    let vimednet: [[(f64, f64); 3]; 6] = [
        [(2.398, 0.554), (0.149, 0.077), (0.146, 0.049)],
        [(2.347, 0.496), (0.136, 0.074), (0.138, 0.043)],
        [(2.326, 0.483), (0.134, 0.061), (0.135, 0.041)],
        [(2.325, 0.481), (0.139, 0.089), (0.136, 0.043)],
        [(2.324, 0.475), (0.166, 0.162), (0.138, 0.050)],
        [(2.317, 0.474), (0.199, 0.215), (0.139, 0.049)],
    ];
    let t2_id = |net: Arch, size: usize, head: Kind, ts: bool| format!("t2-{}-{size}-{}-path{}", net.name(), head_name(head), if ts { "-ts" } else { "" });
    for (size, paper) in cimednet {
        for (c, &(head, ts)) in columns.iter().enumerate() {
            let id = t2_id(Arch::Cimednet, size, head, ts);
            rows.push(Row { id, table: 2, net: Arch::Cimednet, head, loss: LossKind::Path, ts, train_size: size, cells: vec![(size, Some(paper[c]))] });
        }
    }
    for (c, &(head, ts)) in columns.iter().enumerate() {
        let cells = VIMEDNET_SIZES.iter().zip(&vimednet).map(|(&s, p)| (s, Some(p[c]))).collect();
        rows.push(Row { id: t2_id(Arch::Vimednet, 80, head, ts), table: 2, net: Arch::Vimednet, head, loss: LossKind::Path, ts, train_size: 80, cells });
    }
    rows
}
