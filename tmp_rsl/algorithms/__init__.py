from tmp_rsl.algorithms.roa import ROA
from tmp_rsl.algorithms.tmp_student import TMPStorage, TMPStudent
from tmp_rsl.algorithms.ts import TSStudent

__all__ = ["ROA", "TMPStorage", "TMPStudent", "TSStudent"]
