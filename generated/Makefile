# Hand-written (not regenerated). Builds the libraries (the generated code and the plain
# controller API), the examples, and runs the C tests.
CC ?= gcc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic -Werror -Wno-unused-parameter -ffp-contract=off
SANITIZE = -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all
FUZZ_CASES = 100000
FUZZ_SEED = 1

all: libflexarm.a libflexarm_f.a flexarm_main flexarm_sil

flexarm.o: flexarm.c flexarm.h
	$(CC) $(CFLAGS) -c flexarm.c -o $@

flexarm_f.o: flexarm_f.c flexarm_f.h
	$(CC) $(CFLAGS) -c flexarm_f.c -o $@

flexarm_controller.o: flexarm_controller.c flexarm_controller_impl.h flexarm_controller.h flexarm_constants.h flexarm.h
	$(CC) $(CFLAGS) -c flexarm_controller.c -o $@

flexarm_f_controller.o: flexarm_f_controller.c flexarm_controller_impl.h flexarm_controller.h flexarm_constants.h flexarm_f.h
	$(CC) $(CFLAGS) -c flexarm_f_controller.c -o $@

# double: the generated code and the plain API; float: the same for flexarm_f_*
libflexarm.a: flexarm.o flexarm_controller.o
	ar rcs $@ $^

libflexarm_f.a: flexarm_f.o flexarm_f_controller.o
	ar rcs $@ $^

flexarm_main: main.c libflexarm.a
	$(CC) $(CFLAGS) main.c -L. -lflexarm -lm -o $@

flexarm_sil: flexarm_sil.c libflexarm.a libflexarm_f.a
	$(CC) $(CFLAGS) flexarm_sil.c -L. -lflexarm -lflexarm_f -lm -o $@

test_controller: test_controller.c libflexarm.a libflexarm_f.a
	$(CC) $(CFLAGS) test_controller.c -L. -lflexarm -lflexarm_f -lm \
	  -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free -o $@

# The C tests: the closed-loop example stays finite and ends near the reference; the plain
# API passes its checks; the SIL run (controller at 2.5e-4 s, exact y and a 2^20-count
# encoder) meets the tracking targets.
test: flexarm_main flexarm_sil test_controller
	./flexarm_main params_designed.txt 20 2.5e-4 > designed.csv
	tail -n 1 designed.csv | awk -F, '{ e = $$2 - $$3; if (e < 0) e = -e; if (e > 0.05) exit 1 }'
	./flexarm_main params_paper.txt 0.01 2.5e-4 > paper.csv || test $$? -eq 3
	./test_controller params_designed.txt
	./flexarm_sil params_designed.txt 20 2.5e-4 --check-targets
	./flexarm_sil params_designed.txt 20 2.5e-4 --counts 1048576 --check-targets

# Every step function on NaN / inf / 1e300 states and parameters under ASan + UBSan.
sanitize: test_flexarm.c flexarm.c flexarm.h
	$(CC) $(CFLAGS) $(SANITIZE) test_flexarm.c flexarm.c -lm -o test_flexarm
	./test_flexarm params_paper.txt

# FUZZ_CASES random and extreme inputs through the step functions under ASan + UBSan.
fuzz: fuzz_flexarm.c flexarm.c flexarm_f.c flexarm.h flexarm_constants.h
	$(CC) $(CFLAGS) $(SANITIZE) fuzz_flexarm.c flexarm.c flexarm_f.c -lm -o fuzz_flexarm
	./fuzz_flexarm params_designed.txt $(FUZZ_CASES) $(FUZZ_SEED)

# ns per controller step and per closed-loop RHS on this machine (flexarm c-cost adds sizes).
cost: cost_flexarm.c libflexarm.a
	$(CC) $(CFLAGS) cost_flexarm.c -L. -lflexarm -lm -o cost_flexarm
	./cost_flexarm params_designed.txt 20000

clean:
	rm -f *.o libflexarm.a libflexarm_f.a flexarm_main flexarm_sil test_controller test_flexarm fuzz_flexarm \
	  cost_flexarm designed.csv paper.csv

.PHONY: all test sanitize fuzz cost clean
