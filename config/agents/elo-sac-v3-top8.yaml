# Alias of elo-sac-v3 (the authors' server/top8.json), kept for scripts that name the file.
inherit: elo-sac-v3
description: "alias of elo-sac-v3 (the authors' top8.json)"
