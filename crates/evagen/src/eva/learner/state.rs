//! What a checkpoint holds of EVA-Gen's learner, and its restoration.

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;

use super::{EvaGen, Heard, Replayed};
use crate::checkpoint::{f32_bytes, f32s, pack, unpack};
use crate::eva::twin::UniformTwin;

impl EvaGen {
    /// The learner's state for a checkpoint: its random stream, denoiser and messenger with
    /// their optimizers, the EMA target encoder, the diffusion replay and the running moments
    /// of z and y.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let record = |r: ModuleRecord| r.into_bytes().map(|b| b.to_vec()).map_err(|e| e.to_string());
        let optim = |o: &ModuleOptimizer| o.into_bytes().map(|b| b.to_vec()).map_err(|e| e.to_string());
        let replay: Vec<Vec<u8>> = self
            .replay
            .iter()
            .map(|r| {
                let h = &r.heard;
                let fields = [&r.z, &h.obs, &h.mix, &h.noise, &h.fraction, &r.w].map(|v| f32_bytes(v));
                pack(&fields.each_ref().map(|f| &f[..]))
            })
            .collect();
        let sections = [
            serde_json::to_vec(&self.rng).map_err(|e| e.to_string())?,
            record(self.denoiser.clone().into_record())?,
            optim(&self.denoiser_optim)?,
            record(self.vib.clone().into_record())?,
            optim(&self.vib_optim)?,
            record(self.target.target().clone().into_record())?,
            pack(&replay.iter().map(|r| &r[..]).collect::<Vec<_>>()),
            self.latents.to_bytes(),
            self.cib_targets.to_bytes(),
            self.twin.as_ref().map_or(Ok(Vec::new()), UniformTwin::to_bytes)?,
            self.acting.as_ref().map_or(Ok(Vec::new()), |e| record(e.target().clone().into_record()))?,
        ];
        Ok(pack(&sections.each_ref().map(|s| &s[..])))
    }

    /// Restores the state of [`Self::to_bytes`] into a learner built from the same config.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let [
            rng,
            denoiser,
            denoiser_optim,
            vib,
            vib_optim,
            target,
            replay,
            latents,
            cib_targets,
            twin,
            acting,
        ] = unpack(bytes)?[..]
        else {
            return Err("expected 11 sections (a checkpoint of this build's EVA-Gen)".into());
        };
        if let Some(t) = &mut self.twin {
            t.restore(twin).map_err(|e| format!("uniform twin: {e}"))?;
        }
        self.latents.restore(latents).map_err(|e| format!("latent moments: {e}"))?;
        self.cib_targets.restore(cib_targets).map_err(|e| format!("CIB target moments: {e}"))?;
        let record = |b: &[u8], what: &str| {
            ModuleRecord::from_bytes(Bytes::from_bytes_vec(b.to_vec())).map_err(|e| format!("{what}: {e}"))
        };
        let fits =
            |what: &'static str| move |e: burn::store::RecordError| format!("{what} does not fit: {e}");
        let optim = |o: &ModuleOptimizer, b: &[u8], what: &str| {
            o.clone().from_bytes(Bytes::from_bytes_vec(b.to_vec())).map_err(|e| format!("{what}: {e}"))
        };
        self.rng = serde_json::from_slice(rng).map_err(|e| format!("random stream: {e}"))?;
        self.denoiser =
            self.denoiser.clone().try_load_record(record(denoiser, "denoiser")?).map_err(fits("denoiser"))?;
        self.denoiser_optim = optim(&self.denoiser_optim, denoiser_optim, "denoiser optimizer")?;
        self.networks_changed();
        self.vib = self.vib.clone().try_load_record(record(vib, "messenger")?).map_err(fits("messenger"))?;
        self.vib_optim = optim(&self.vib_optim, vib_optim, "messenger optimizer")?;
        let target = self
            .target
            .target()
            .clone()
            .try_load_record(record(target, "target encoder")?)
            .map_err(fits("target encoder"))?;
        self.target.set_target(target);
        if let Some(ema) = &mut self.acting {
            let copy = ema.target().clone().try_load_record(record(acting, "acting denoiser")?);
            ema.set_target(copy.map_err(fits("acting denoiser"))?);
        }
        let r = &self.record;
        let want = [
            r.z.len(),
            r.heard.obs.len(),
            r.heard.mix.len(),
            r.heard.noise.len(),
            r.sigma.len(),
            r.sigma.len(),
        ];
        self.replay.clear();
        for rollout in unpack(replay)? {
            let fields = unpack(rollout)?.into_iter().map(f32s).collect::<Result<Vec<_>, _>>()?;
            let lens: Vec<usize> = fields.iter().map(Vec::len).collect();
            if lens != want {
                return Err(format!("replay rollout of sizes {lens:?}, this config has {want:?}"));
            }
            let [z, obs, mix, noise, fraction, w] = <[Vec<f32>; 6]>::try_from(fields).expect("six fields");
            self.replay.push_back(Replayed { z, heard: Heard { obs, mix, noise, fraction }, w });
        }
        Ok(())
    }
}
