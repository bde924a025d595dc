from tmp_rsl.algorithms.tmp_student import TMPStorage, TMPStudent

__all__ = ["TMPStorage", "TMPStudent"]
