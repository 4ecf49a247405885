//! `cargo xtask reproduce`: the paper's Tables I and II, one resumable folder per row, and
//! the floor of Table I's task (`experiments::reproduce`).

use std::path::PathBuf;

use anyhow::bail;
use experiments::reproduce::{Options, Recipe, Scale, floor};

/// Flags of `reproduce`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which table.
    #[arg(long, value_enum, default_value_t = TableArg::All)]
    pub table: TableArg,
    /// quick (small datasets, capped epochs: minutes per row) or full (the paper's protocol:
    /// 5000 per digit, patience 60; an hour or more per row on 2 cores).
    #[arg(long, value_enum, default_value_t = ScaleArg::Quick)]
    pub scale: ScaleArg,
    /// paper (the paper's protocol), or a recipe of ours for the AL-DMP path-loss rows.
    #[arg(long, value_enum, default_value_t = RecipeArg::Paper)]
    pub recipe: RecipeArg,
    /// Only these row ids, comma-separated (see `--list`).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Print the rows with their ids and exit.
    #[arg(long)]
    pub list: bool,
    /// Where the rows' folders go.
    #[arg(long, default_value = "runs/reproduce")]
    pub root: PathBuf,
    /// Where table{1,2}.{json,md} and the figures go.
    #[arg(long, default_value = "docs/results")]
    pub results: PathBuf,
    /// A time budget for the paper's protocol: stop each row after at most N epochs (when its
    /// early stopping has not come first). The cell records the cap it ran under and the
    /// tables mark it; a later run with a larger budget, or none, resumes such a row from its
    /// last checkpoint and replaces its result, which is then that of an uncapped run.
    #[arg(long, value_name = "N")]
    pub max_epochs: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Instead of training: rewrite table{1,2}.md and recipe.md from the cells the results
    /// files record (and any finished rows under --root).
    #[arg(long, conflicts_with_all = ["only", "list", "max_epochs", "recipe", "table", "floor"])]
    pub tables_only: bool,
    /// Instead of training: measure how far apart the paths that draw exactly the same
    /// Table I image lie (a floor for any predictor), on this scale's s-MNIST test split, and
    /// write floor.md with floor.json or floor_generator.json (--floor-prior).
    #[arg(long, conflicts_with_all = ["only", "list", "max_epochs", "recipe", "table"])]
    pub floor: bool,
    /// Instead of training: measure why the finished VIMEDNet row trained at 80 px
    /// (t2-vimednet-80-aldmp-path-ts under --root) reads 60 px images worse, by the patch's
    /// distance to the border, cut from its 80 px images and padded; writes table2_small.{json,md}.
    #[arg(long, conflicts_with_all = ["only", "list", "max_epochs", "recipe", "table", "floor", "tables_only"])]
    pub small_images: bool,
    /// With --floor: how many test samples to walk.
    #[arg(long, default_value_t = 200, requires = "floor")]
    pub floor_samples: usize,
    /// With --floor: steps of each walk after its burn-in (200 paths are kept of them).
    #[arg(long, default_value_t = 2000, requires = "floor")]
    pub floor_steps: usize,
    /// With --floor: what the walk moves through: any AL-DMP (floor.json), or the digits
    /// the generator draws (floor_generator.json: the floor of the task itself).
    #[arg(long, value_enum, default_value_t = FloorPriorArg::Aldmp, requires = "floor")]
    pub floor_prior: FloorPriorArg,
}

/// `--table`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TableArg {
    /// Table I.
    #[value(name = "1")]
    One,
    /// Table II.
    #[value(name = "2")]
    Two,
    /// Both.
    All,
}

/// `--scale`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScaleArg {
    /// Small datasets, capped epochs.
    Quick,
    /// The paper's protocol.
    Full,
    /// A few samples and one epoch (the test suite's).
    #[value(hide = true)]
    Tiny,
}

/// The size of a reproduction.

/// `--recipe`: how a row is trained, the paper's protocol or one of our levers
/// (`docs/results/recipe.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RecipeArg {
    /// The original settings: the dataset's fixed training split, constant lr 5e-4, patience 60.
    Paper,
    /// Fresh samples from the generator every epoch (as many as the training split holds).
    Fresh,
    /// lr 1e-3 with a 3-epoch warm-up and a cosine decay to 1 % over the epoch budget.
    Cosine,
    /// Both levers.
    Ours,
    /// `ours` over a longer epoch budget (the scale's `long_epochs`), the cosine stretched
    /// to it: whether `ours` stopped short of what the network can learn.
    Long,
    /// `long` with the decoder's narrow layers widened to [`WIDE_CODE`](experiments::reproduce::WIDE_CODE) (`nets::table`): whether
    /// the paper's 20-wide bottleneck limits the accuracy once overfitting is gone.
    Wide,
    /// `wide` with the code [`WIDER_CODE`](experiments::reproduce::WIDER_CODE) wide and mini-batches of [`WIDER_BATCH`](experiments::reproduce::WIDER_BATCH) (twice
    /// the steps per epoch): how far a wider decoder and more steps take it.
    Wider,
}

impl From<RecipeArg> for Recipe {
    fn from(r: RecipeArg) -> Recipe {
        match r {
            RecipeArg::Paper => Recipe::Paper,
            RecipeArg::Fresh => Recipe::Fresh,
            RecipeArg::Cosine => Recipe::Cosine,
            RecipeArg::Ours => Recipe::Ours,
            RecipeArg::Long => Recipe::Long,
            RecipeArg::Wide => Recipe::Wide,
            RecipeArg::Wider => Recipe::Wider,
        }
    }
}

/// `--floor-prior`: what the floor's walk moves through.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FloorPriorArg {
    /// Every AL-DMP near the sample's fit.
    Aldmp,
    /// The digits s-MNIST's generator draws.
    Generator,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let name = match args.scale {
        ScaleArg::Quick => "quick",
        ScaleArg::Full => "full",
        ScaleArg::Tiny => "tiny",
    };
    let scale = Scale::from_name(name).expect("every ScaleArg names a scale");
    let tables: Vec<u8> = match args.table {
        TableArg::One => vec![1],
        TableArg::Two => vec![2],
        TableArg::All => vec![1, 2],
    };
    let recipe = Recipe::from(args.recipe);
    match args.max_epochs {
        Some(0) => bail!("--max-epochs 0: a row needs at least one epoch"),
        // Our recipes' learning rate follows the epoch budget (cosine decay), so a cap would
        // change the schedule rather than stop it early.
        Some(_) if recipe != Recipe::Paper => {
            bail!("--max-epochs is for --recipe paper (recipe {} schedules its learning rate over its whole budget)", recipe.name())
        }
        _ => {}
    }
    if args.floor {
        if args.floor_samples == 0 || args.floor_steps == 0 {
            bail!("--floor needs at least one sample and one step (--floor-samples {}, --floor-steps {})", args.floor_samples, args.floor_steps);
        }
        crate::set_threads(args.threads)?;
        let opts = floor::FloorOptions {
            prior: match args.floor_prior {
                FloorPriorArg::Aldmp => floor::FloorPrior::Aldmp,
                FloorPriorArg::Generator => floor::FloorPrior::Generator,
            },
            samples: args.floor_samples,
            steps: args.floor_steps,
            burn_in: (args.floor_steps / 4).max(400),
            thin: (args.floor_steps / 200).max(1),
            seed: 1,
        };
        return experiments::reproduce::floor(&args.root, &args.results, &scale, &opts);
    }
    if args.small_images {
        return experiments::reproduce::small::run(&args.root, &args.results, &scale);
    }
    let all = experiments::reproduce::rows::all();
    if let Some(bad) = args.only.iter().find(|id| !all.iter().any(|r| &r.id == *id)) {
        bail!("--only: no row {bad:?} (`cargo xtask reproduce --list` prints the ids)");
    }
    if let Some(bad) = all.iter().find(|r| args.only.contains(&r.id) && !recipe.applies(r)) {
        bail!("--recipe {} is for the AL-DMP path-loss rows; {} is not one", recipe.name(), bad.id);
    }
    let opts = Options { tables, scale, recipe, only: args.only.clone(), root: args.root.clone(), results: args.results.clone(), max_epochs: args.max_epochs };
    if args.list {
        experiments::reproduce::list(&opts);
        return Ok(());
    }
    if args.tables_only {
        return experiments::reproduce::rewrite_tables(&opts);
    }
    if experiments::reproduce::selected(&opts).is_empty() {
        bail!("--only names no row of table {:?}", opts.tables);
    }
    crate::set_threads(args.threads)?;
    experiments::reproduce::run(&opts)
}
