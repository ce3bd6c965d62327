# Hand-written (not regenerated). Builds the static library, the example and runs the C test.
CC ?= gcc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic -Werror -Wno-unused-parameter -ffp-contract=off

all: libflexarm.a flexarm_main

flexarm.o: flexarm.c flexarm.h
	$(CC) $(CFLAGS) -c flexarm.c -o $@

libflexarm.a: flexarm.o
	ar rcs $@ $^

flexarm_main: main.c libflexarm.a
	$(CC) $(CFLAGS) main.c -L. -lflexarm -lm -o $@

# The C test: the designed scenario must stay finite and end near the reference.
test: flexarm_main
	./flexarm_main params_designed.txt 20 2.5e-4 > designed.csv
	tail -n 1 designed.csv | awk -F, '{ e = $$2 - $$3; if (e < 0) e = -e; if (e > 0.05) exit 1 }'
	./flexarm_main params_paper.txt 0.01 2.5e-4 > paper.csv || test $$? -eq 3

# Every step function on NaN / inf / 1e300 states and parameters under ASan + UBSan.
sanitize: test_flexarm.c flexarm.c flexarm.h
	$(CC) $(CFLAGS) -fsanitize=address,undefined -fno-sanitize-recover=undefined -g test_flexarm.c flexarm.c -lm -o test_flexarm
	./test_flexarm params_paper.txt

clean:
	rm -f flexarm.o libflexarm.a flexarm_main designed.csv paper.csv test_flexarm

.PHONY: all test sanitize clean
