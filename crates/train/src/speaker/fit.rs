//! Training the speaker (EnvDrop's speaker, a transformer here): teacher-forced cross-entropy
//! of each instruction's next word given its path, AdamW with warm-up and linear decay, and
//! after every epoch the validation split's loss and corpus BLEU-4 (each path written once,
//! against all of its instructions). The epoch with the best BLEU is kept.

use super::bleu::corpus_bleu;
use super::corpus::{features_name, path_batch, Corpus, SpeakerBatch, MAX_NODES};
use super::vocab::{words, Vocab, PAD};
use super::{file, SpeakerConfig};
use crate::checkpoint::append;
use crate::error::{Result, TrainError};
use crate::optim::{clip_global_norm, learning_rate};
use crate::setup::Setup;
use crate::threads::on_workers;
use crate::trainer::derived_seed;
use crate::workers::worker_copy;
use burn::nn::loss::CrossEntropyLossConfig;
use burn::optim::{AdamWConfig, GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use me_model::dropout::seed_dropout;
use me_model::speaker::{SpeakerNet, SpeakerNetConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// A batch's loss and gradients over `workers` threads ([`on_workers`]), each differentiating
/// its share on its own copy of `net`, weighted by its share of the batch's words so that the
/// sum is the batch's mean; dropout masks seeded by (`seed`, worker).
#[allow(clippy::too_many_arguments)]
fn batch_gradients(
    net: &SpeakerNet,
    corpus: &Corpus,
    items: &[usize],
    (vocab, smoothing): (usize, f64),
    workers: usize,
    seed: u64,
    device: &Device,
) -> (f64, GradientsParams) {
    let workers = workers.clamp(1, items.len());
    let per = items.len().div_ceil(workers);
    let shards: Vec<&[usize]> = items.chunks(per).collect();
    let total: usize = items.iter().map(|&i| corpus.targets(i)).sum();
    let copies: Vec<SpeakerNet> = shards.iter().map(|_| worker_copy(net)).collect();
    let results = on_workers(shards.len(), |w| {
        seed_dropout(derived_seed(seed, "worker", w));
        let words: usize = shards[w].iter().map(|&i| corpus.targets(i)).sum();
        let batch = corpus.batch(shards[w], device);
        let loss = batch_loss(&copies[w], batch, vocab, smoothing)
            .mul_scalar(words as f64 / total.max(1) as f64);
        let value = loss.clone().into_scalar::<f32>() as f64;
        (
            value,
            GradientsParams::from_grads(loss.backward(), &copies[w]),
        )
    });
    let mut acc = GradientsAccumulator::<SpeakerNet>::new();
    let mut loss = 0.0;
    for (value, grads) in results {
        loss += value;
        acc.accumulate(net, grads);
    }
    (loss, acc.grads())
}

/// Mean cross-entropy per word of a batch (padding left out), `[1]`.
pub fn batch_loss(
    net: &SpeakerNet,
    batch: SpeakerBatch,
    vocab: usize,
    smoothing: f64,
) -> Tensor<1> {
    let device = batch.steps.device();
    let memory = net.encode(batch.steps, batch.step_mask);
    let logits = net.decode(batch.words, batch.word_mask, &memory);
    let [b, l, _] = logits.dims();
    let mut ce = CrossEntropyLossConfig::new().with_pad_tokens(Some(vec![PAD]));
    if smoothing > 0.0 {
        ce = ce.with_smoothing(Some(smoothing as f32));
    }
    ce.init(&device)
        .forward(logits.reshape([b * l, vocab]), batch.targets)
}

/// One line of the speaker's `metrics.jsonl`, per epoch.
#[derive(Debug, Clone, Serialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub updates: usize,
    pub train_loss: f64,
    pub val_loss: f64,
    /// Corpus BLEU-4 of the validation paths, in percent.
    pub val_bleu: f64,
    pub seconds: f64,
    pub best: bool,
}

/// What the caller sees of the fit (progress bars).
pub trait FitHooks {
    fn batch(&self, _epoch: usize, _done: usize, _total: usize, _loss: f64) {}
    fn epoch(&self, _log: &EpochLog) {}
}

/// Validation loss (no dropout) of every instruction of `corpus`.
fn validation_loss(net: &SpeakerNet, corpus: &Corpus, vocab: usize, device: &Device) -> f64 {
    let all: Vec<usize> = (0..corpus.instructions.len()).collect();
    let (mut sum, mut n) = (0.0, 0usize);
    for chunk in all.chunks(128) {
        let loss = batch_loss(net, corpus.batch(chunk, device), vocab, 0.0);
        sum += loss.into_scalar::<f32>() as f64 * chunk.len() as f64;
        n += chunk.len();
    }
    sum / n.max(1) as f64
}

/// Corpus BLEU-4 in percent of the speaker's (greedy) instructions for the first `limit`
/// paths of `corpus` (0: all).
pub fn corpus_paths_bleu(
    net: &SpeakerNet,
    corpus: &Corpus,
    vocab: &Vocab,
    max_words: usize,
    limit: usize,
    device: &Device,
) -> f64 {
    let n = match limit {
        0 => corpus.paths.len(),
        k => k.min(corpus.paths.len()),
    };
    let mut candidates = Vec::with_capacity(n);
    let ids: Vec<usize> = (0..n).collect();
    for chunk in ids.chunks(128) {
        let paths: Vec<&[f32]> = chunk.iter().map(|&p| corpus.paths[p].as_slice()).collect();
        let (steps, mask) = path_batch(&paths, corpus.step_dim, device);
        let specials = (super::vocab::BOS, super::vocab::EOS, max_words);
        let written = net.write(steps, mask, specials, 0.0, &mut || 0.0);
        candidates.extend(written.iter().map(|w| words(&vocab.decode(w))));
    }
    100.0 * corpus_bleu(&candidates, &corpus.references[..n])
}

/// `epoch-N.safetensors` in a speaker's run folder (`speaker.keep_epochs`).
pub fn epoch_file(out: &std::path::Path, epoch: usize) -> std::path::PathBuf {
    out.join(format!("epoch-{epoch}.safetensors"))
}

/// Trains a speaker on the run's training split and writes `speaker.safetensors` (the best
/// epoch by validation BLEU), `metrics.jsonl` and, with `cfg.keep_epochs`, every epoch's
/// `epoch-N.safetensors` to `cfg.out`.
pub fn fit(setup: &Setup, cfg: &SpeakerConfig, hooks: &dyn FitHooks) -> Result<Vec<EpochLog>> {
    let seed = setup.config.seed;
    let device = setup.config.model.device.device(true);
    let train_eps = setup.episodes(&setup.config.data.train_split)?;
    let val_eps = setup.episodes(&cfg.val_split)?;
    let vocab = Vocab::build(
        train_eps.iter().map(|e| e.instruction.as_str()),
        cfg.min_count,
    );
    let train = Corpus::new(setup, &train_eps, &vocab, (cfg.max_words, cfg.headings))?;
    let val = Corpus::new(setup, &val_eps, &vocab, (cfg.max_words, cfg.headings))?;
    if train.instructions.is_empty() || val.instructions.is_empty() {
        return Err(TrainError::Invalid(
            "the speaker needs instructions in both the training and the validation split".into(),
        ));
    }
    let net_cfg = SpeakerNetConfig::new(train.step_dim, vocab.len())
        .with_hidden(cfg.hidden)
        .with_heads(cfg.heads)
        .with_encoder_layers(cfg.encoder_layers)
        .with_decoder_layers(cfg.decoder_layers)
        .with_dropout(cfg.dropout)
        .with_max_steps(MAX_NODES)
        .with_max_words(cfg.max_words);
    device.seed(derived_seed(seed, "speaker-init", 0));
    let mut net = net_cfg.init(&device);
    let mut optim = AdamWConfig::new()
        .with_weight_decay(cfg.weight_decay as f32)
        .init();
    std::fs::create_dir_all(&cfg.out).map_err(|e| me_env::EnvError::io(&cfg.out, e))?;
    let log_path = cfg.out.join("metrics.jsonl");
    let _ = std::fs::remove_file(&log_path);
    // Epoch files of an earlier, longer run in the same folder would pass for this run's.
    for n in cfg.epochs + 1.. {
        if std::fs::remove_file(epoch_file(&cfg.out, n)).is_err() {
            break;
        }
    }
    let name = features_name(setup);
    let kept = cfg.out.join("speaker.safetensors");
    let per_epoch = train.instructions.len().div_ceil(cfg.batch_size);
    let workers = cfg.workers;
    let total = per_epoch * cfg.epochs;
    let start = std::time::Instant::now();
    let (mut logs, mut best, mut updates) = (Vec::new(), f64::NEG_INFINITY, 0usize);
    for epoch in 0..cfg.epochs {
        let mut rng = ChaCha8Rng::seed_from_u64(derived_seed(seed, "speaker-epoch", epoch));
        let mut sum = 0.0;
        for (k, chunk) in train
            .epoch_batches(cfg.batch_size, &mut rng)
            .iter()
            .enumerate()
        {
            let step_seed = derived_seed(seed, "speaker-dropout", updates);
            let (value, mut grads) = batch_gradients(
                &net,
                &train,
                chunk,
                (vocab.len(), cfg.label_smoothing),
                workers,
                step_seed,
                &device,
            );
            if !value.is_finite() {
                return Err(TrainError::Invalid(format!(
                    "speaker epoch {}, batch {}: the loss is {value}; lower speaker.lr",
                    epoch + 1,
                    k + 1
                )));
            }
            clip_global_norm(&net, &mut grads, cfg.grad_clip);
            let lr = learning_rate(updates, cfg.warmup_iters, total, cfg.lr);
            net = optim.step(lr, net, grads);
            updates += 1;
            sum += value;
            hooks.batch(epoch, k + 1, per_epoch, sum / (k + 1) as f64);
        }
        let valid = net.valid();
        let val_loss = validation_loss(&valid, &val, vocab.len(), &device);
        let bleu = corpus_paths_bleu(
            &valid,
            &val,
            &vocab,
            cfg.max_words,
            cfg.bleu_episodes,
            &device,
        );
        let improved = bleu > best;
        if cfg.keep_epochs {
            let path = epoch_file(&cfg.out, epoch + 1);
            file::save(&valid, &net_cfg, &vocab, &name, &path)?;
            if improved {
                // The same bytes as the epoch's file, not a second serialisation.
                let bytes = std::fs::read(&path).map_err(|e| me_env::EnvError::io(&path, e))?;
                me_env::io::write_atomic(&kept, &bytes)?;
            }
        } else if improved {
            file::save(&valid, &net_cfg, &vocab, &name, &kept)?;
        }
        if improved {
            best = bleu;
        }
        let log = EpochLog {
            epoch: epoch + 1,
            updates,
            train_loss: sum / per_epoch as f64,
            val_loss,
            val_bleu: bleu,
            seconds: start.elapsed().as_secs_f64(),
            best: improved,
        };
        append(&log_path, std::slice::from_ref(&log))?;
        hooks.epoch(&log);
        logs.push(log);
    }
    Ok(logs)
}
