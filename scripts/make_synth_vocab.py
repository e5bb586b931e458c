#!/usr/bin/env python3
"""Build the word-level tokenizer of the synthetic demo (configs/synth_tokenizer.json) from
the instructions of synthetic worlds written by `meta-explore data synth --out DIR`.
Run once; the output is committed so that runs are deterministic.
With --soon it reads the SOON instructions (soon/SOON_*.json, their `full` text) instead:
configs/synth_soon_tokenizer.json.

usage: make_synth_vocab.py [--soon] OUT.json DIR [DIR ...]
needs: tokenizers
"""
import glob
import json
import os
import sys

from tokenizers import Tokenizer, normalizers, pre_tokenizers, processors
from tokenizers.models import WordLevel
from tokenizers.trainers import WordLevelTrainer


def main():
    args = sys.argv[1:]
    soon = args[:1] == ["--soon"]
    if soon:
        args = args[1:]
    out, dirs = args[0], args[1:]
    texts = []
    for d in dirs:
        if soon:
            for f in sorted(glob.glob(os.path.join(d, "soon", "SOON_*.json"))):
                for item in json.load(open(f)):
                    texts.extend(i["full"] for i in item["instructions"])
            continue
        for f in sorted(glob.glob(os.path.join(d, "r2r", "R2R_*.json"))):
            for item in json.load(open(f)):
                texts.extend(item["instructions"])
    special = ["[PAD]", "[UNK]", "[CLS]", "[SEP]"]
    tok = Tokenizer(WordLevel(unk_token="[UNK]"))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.BertPreTokenizer()
    tok.train_from_iterator(texts, WordLevelTrainer(special_tokens=special, min_frequency=1))
    tok.post_processor = processors.TemplateProcessing(
        single="[CLS] $A [SEP]",
        special_tokens=[("[CLS]", tok.token_to_id("[CLS]")), ("[SEP]", tok.token_to_id("[SEP]"))],
    )
    tok.save(out)
    print(f"{out}: {tok.get_vocab_size()} tokens from {len(texts)} instructions")


if __name__ == "__main__":
    main()
